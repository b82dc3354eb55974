//! Transformer blocks (pre-LN or post-LN, GELU MLP) and a stack of them.

use crate::attention::MultiHeadAttention;
use crate::layers::{Activation, Ctx, Dropout, LayerNorm, LinearInit, linear_init, linear_params};
use candle_core::{Module, Result, Tensor};
use candle_nn::{Linear, VarBuilder};
use serde::{Deserialize, Serialize};

/// Where the LayerNorms sit in a block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormPlacement {
    /// `x = x + Drop(Attn(LN(x)))`, `x = x + Drop(MLP(LN(x)))` (GPT-2, PyTorch `norm_first`).
    Pre,
    /// `x = LN(x + Drop(Attn(x)))`, `x = LN(x + Drop(MLP(x)))` (original Transformer).
    Post,
}

/// How a stack's linear layers start.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightInit {
    /// PyTorch's `nn.Linear` default everywhere.
    Torch,
    /// GPT-2 / minGPT: weights N(0, 0.02²), biases 0; with `scaled_residual`, the residual
    /// projections (`attn.out`, `fc2`) start with std 0.02/√(2·layers).
    Gpt2 { scaled_residual: bool },
}

crate::serde_defaults! {
    d_activation: Activation = Activation::Gelu;
    d_init: WeightInit = WeightInit::Torch;
    d_heads: usize = 1;
    d_layers: usize = 1;
    d_dropout: f32 = 0.1;
    d_norm: NormPlacement = NormPlacement::Pre;
    d_eps: f64 = 1e-5;
}

/// Hyperparameters of a [`Transformer`] stack.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransformerConfig {
    pub hidden: usize,
    #[serde(default = "d_heads")]
    pub heads: usize,
    #[serde(default = "d_layers")]
    pub layers: usize,
    /// MLP width; `None` means 4 × hidden.
    #[serde(default)]
    pub ff: Option<usize>,
    /// Attention-probability, residual and MLP dropout.
    #[serde(default = "d_dropout")]
    pub dropout: f32,
    /// Attention-probability dropout when it differs from `dropout`.
    #[serde(default)]
    pub attn_dropout: Option<f32>,
    /// The MLP's non-linearity.
    #[serde(default = "d_activation")]
    pub activation: Activation,
    #[serde(default = "d_init")]
    pub init: WeightInit,
    #[serde(default = "d_norm")]
    pub norm: NormPlacement,
    /// A LayerNorm after the last block.
    #[serde(default)]
    pub final_norm: bool,
    #[serde(default = "d_eps")]
    pub ln_eps: f64,
}

impl TransformerConfig {
    pub fn new(hidden: usize, heads: usize, layers: usize) -> Self {
        Self {
            hidden,
            heads,
            layers,
            ff: None,
            dropout: d_dropout(),
            attn_dropout: None,
            activation: d_activation(),
            init: d_init(),
            norm: d_norm(),
            final_norm: false,
            ln_eps: d_eps(),
        }
    }

    pub fn ff_dim(&self) -> usize {
        self.ff.unwrap_or(4 * self.hidden)
    }

    /// How the input-side (`q`, `k`, `v`, `fc1`) and residual-side (`attn.out`, `fc2`) linear
    /// layers start.
    fn linear_inits(&self) -> (LinearInit, LinearInit) {
        match self.init {
            WeightInit::Torch => (LinearInit::Torch, LinearInit::Torch),
            WeightInit::Gpt2 { scaled_residual } => {
                let out = if scaled_residual { 0.02 / (2.0 * self.layers.max(1) as f64).sqrt() } else { 0.02 };
                (LinearInit::Normal { std: 0.02 }, LinearInit::Normal { std: out })
            }
        }
    }

    pub fn block_params(&self) -> usize {
        let (h, f) = (self.hidden, self.ff_dim());
        MultiHeadAttention::params(h) + 2 * LayerNorm::params(h) + linear_params(h, f) + linear_params(f, h)
    }

    /// Parameter count of the whole stack.
    pub fn params(&self) -> usize {
        self.layers * self.block_params() + if self.final_norm { LayerNorm::params(self.hidden) } else { 0 }
    }
}

/// One block: parameters `ln1`, `attn`, `ln2`, `fc1` (h → ff), `fc2` (ff → h).
#[derive(Clone, Debug)]
pub struct Block {
    ln1: LayerNorm,
    attn: MultiHeadAttention,
    ln2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
    drop: Dropout,
    norm: NormPlacement,
    activation: Activation,
}

impl Block {
    pub fn new(cfg: &TransformerConfig, vb: VarBuilder) -> Result<Self> {
        let (h, f) = (cfg.hidden, cfg.ff_dim());
        let (init, out_init) = cfg.linear_inits();
        let attn_dropout = cfg.attn_dropout.unwrap_or(cfg.dropout);
        Ok(Self {
            ln1: LayerNorm::new(h, cfg.ln_eps, vb.pp("ln1"))?,
            attn: MultiHeadAttention::with_init(h, cfg.heads, attn_dropout, init, out_init, vb.pp("attn"))?,
            ln2: LayerNorm::new(h, cfg.ln_eps, vb.pp("ln2"))?,
            fc1: linear_init(h, f, init, vb.pp("fc1"))?,
            fc2: linear_init(f, h, out_init, vb.pp("fc2"))?,
            drop: Dropout::new(cfg.dropout),
            norm: cfg.norm,
            activation: cfg.activation,
        })
    }

    /// fc2(act(fc1(x))); its dropout is applied with the residual add.
    fn mlp(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.activation.apply(&crate::fused::linear(&self.fc1, x)?)?;
        crate::fused::linear(&self.fc2, &h)
    }

    /// `x`: `[B, T, h]`; `mask` as in [`MultiHeadAttention::forward`].
    pub fn forward(&self, x: &Tensor, mask: Option<&Tensor>, ctx: &mut Ctx) -> Result<Tensor> {
        match self.norm {
            NormPlacement::Pre => {
                let a = self.attn.forward(&self.ln1.forward(x)?, mask, ctx)?;
                let x = self.drop.forward_add(x, &a, ctx)?;
                let m = self.mlp(&self.ln2.forward(&x)?)?;
                self.drop.forward_add(&x, &m, ctx)
            }
            NormPlacement::Post => {
                let a = self.attn.forward(x, mask, ctx)?;
                let x = self.ln1.forward(&self.drop.forward_add(x, &a, ctx)?)?;
                let m = self.mlp(&x)?;
                self.ln2.forward(&self.drop.forward_add(&x, &m, ctx)?)
            }
        }
    }
}

/// A stack of blocks (`blocks.{i}`) and an optional final LayerNorm (`ln_f`).
#[derive(Clone, Debug)]
pub struct Transformer {
    blocks: Vec<Block>,
    ln_f: Option<LayerNorm>,
}

impl Transformer {
    pub fn new(cfg: &TransformerConfig, vb: VarBuilder) -> Result<Self> {
        let blocks = (0..cfg.layers).map(|i| Block::new(cfg, vb.pp("blocks").pp(i))).collect::<Result<_>>()?;
        let ln_f = if cfg.final_norm { Some(LayerNorm::new(cfg.hidden, cfg.ln_eps, vb.pp("ln_f"))?) } else { None };
        Ok(Self { blocks, ln_f })
    }

    pub fn forward(&self, x: &Tensor, mask: Option<&Tensor>, ctx: &mut Ctx) -> Result<Tensor> {
        let mut x = x.clone();
        for b in &self.blocks {
            x = b.forward(&x, mask, ctx)?;
        }
        match &self.ln_f {
            Some(ln) => ln.forward(&x),
            None => Ok(x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attention::{causal_mask, key_padding_mask};
    use crate::init::seeded_var_builder;
    use crate::layers::Activation;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    fn stack(norm: NormPlacement) -> (VarMap, Transformer, TransformerConfig) {
        let vm = VarMap::new();
        let vb = seeded_var_builder(&vm, 3, DType::F32, &Device::Cpu);
        let mut cfg = TransformerConfig::new(16, 2, 2);
        cfg.norm = norm;
        cfg.final_norm = true;
        let t = Transformer::new(&cfg, vb).unwrap();
        (vm, t, cfg)
    }

    #[test]
    fn parameter_count_matches_the_varmap() {
        let (vm, _, cfg) = stack(NormPlacement::Pre);
        let n: usize = vm.all_vars().iter().map(|v| v.elem_count()).sum();
        assert_eq!(n, cfg.params());
        // 4·(16·16+16) + 2·32 + (16·64+64) + (64·16+16) per block, 2 blocks, + 32.
        assert_eq!(cfg.params(), 2 * (1088 + 64 + 1088 + 1040) + 32);
    }

    #[test]
    fn causal_and_padding_masks_hide_keys_exactly() {
        for norm in [NormPlacement::Pre, NormPlacement::Post] {
            let (_, t, _) = stack(norm);
            let dev = Device::Cpu;
            let x = Tensor::randn(0f32, 1.0, (2, 6, 16), &dev).unwrap();
            let keep = Tensor::new(&[[1f32, 1., 0., 1., 1., 1.], [1., 1., 1., 1., 1., 1.]], &dev).unwrap();
            let mask = causal_mask(6, &dev).unwrap().broadcast_add(&key_padding_mask(&keep).unwrap()).unwrap();
            let y = t.forward(&x, Some(&mask), &mut Ctx::eval()).unwrap();
            // Perturb position 4 of both rows and position 2 (a padded key) of row 0.
            let mut xv = x.to_vec3::<f32>().unwrap();
            for row in xv.iter_mut().take(2) {
                for v in row[4].iter_mut() {
                    *v += 3.0;
                }
            }
            for v in xv[0][2].iter_mut() {
                *v -= 5.0;
            }
            let x2 = Tensor::new(xv, &dev).unwrap();
            let y2 = t.forward(&x2, Some(&mask), &mut Ctx::eval()).unwrap();
            let (a, b) = (y.to_vec3::<f32>().unwrap(), y2.to_vec3::<f32>().unwrap());
            for r in 0..2 {
                for p in [0, 1, 3] {
                    assert_eq!(a[r][p], b[r][p], "{norm:?} row {r} pos {p}");
                }
                assert_ne!(a[r][4], b[r][4]);
            }
        }
    }

    #[test]
    fn dropout_is_seeded_and_off_in_eval() {
        let (_, t, _) = stack(NormPlacement::Pre);
        let x = Tensor::ones((1, 4, 16), DType::F32, &Device::Cpu).unwrap();
        let run = |seed| {
            let mut rng = augur_plugin::Rng::new(seed);
            t.forward(&x, None, &mut Ctx::train(&mut rng)).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
        let e1 = t.forward(&x, None, &mut Ctx::eval()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let e2 = t.forward(&x, None, &mut Ctx::eval()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(e1, e2);
    }

    #[test]
    fn gpt2_init_and_the_activation_are_the_configs() {
        let vm = VarMap::new();
        let vb = seeded_var_builder(&vm, 5, DType::F32, &Device::Cpu);
        let mut cfg = TransformerConfig::new(64, 2, 3);
        cfg.init = WeightInit::Gpt2 { scaled_residual: true };
        cfg.activation = Activation::Relu;
        let t = Transformer::new(&cfg, vb).unwrap();
        let data = vm.data().lock().unwrap();
        let std_of = |name: &str| {
            let v = data[name].as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let m = v.iter().sum::<f32>() / v.len() as f32;
            (v.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / v.len() as f32).sqrt()
        };
        // q and fc1 start at N(0, 0.02²); attn.out and fc2 at 0.02/√(2·3); biases at 0.
        assert!((std_of("blocks.0.attn.q.weight") - 0.02).abs() < 0.002);
        assert!((std_of("blocks.1.fc1.weight") - 0.02).abs() < 0.002);
        let scaled = 0.02 / 6f32.sqrt();
        assert!((std_of("blocks.2.attn.out.weight") - scaled).abs() < 0.001);
        assert!((std_of("blocks.0.fc2.weight") - scaled).abs() < 0.001);
        assert_eq!(std_of("blocks.0.fc1.bias"), 0.0);
        drop(data);
        // ReLU in the MLP: a block on a ReLU config differs from the same weights with GELU.
        let x = Tensor::randn(0f32, 1.0, (1, 3, 64), &Device::Cpu).unwrap();
        let relu = t.forward(&x, None, &mut Ctx::eval()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        cfg.activation = Activation::Gelu;
        let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
        let gelu = Transformer::new(&cfg, vb).unwrap();
        let g = gelu.forward(&x, None, &mut Ctx::eval()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert!(relu.iter().zip(&g).any(|(a, b)| (a - b).abs() > 1e-4));
    }
}
