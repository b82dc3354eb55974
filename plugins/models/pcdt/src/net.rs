//! The three networks: trajectory encoder, decoder, and causal policy.

use crate::config::{
    ActionHead, Conditioning, EncoderLayout, LatentEncoding, MaskedTokens, PcdtConfig, TimestepEmbedding,
};
use augur_nn::{
    Ctx, GaussianMixture, LayerNorm, PeKind, Transformer, causal_mask, key_padding_mask, linear, sinusoidal,
};
use candle_core::{DType, Module, Result, Tensor};
use candle_nn::{Embedding, Init, Linear, VarBuilder};

fn index_rows(table: &Tensor, idx: &[usize]) -> Result<Tensor> {
    let i = Tensor::from_vec(idx.iter().map(|&i| i as u32).collect::<Vec<_>>(), idx.len(), table.device())?;
    table.index_select(&i, 0)
}

/// f_E: bidirectional transformer over `[g, E_1..E_k, s_1..s_k]` (METHOD.md §2).
pub struct Encoder {
    goal_embed: Linear,
    state_embed: Linear,
    /// The k learned dummy tokens E_i (`encoder.dummy`, [k, hidden]).
    dummy: Tensor,
    tf: Transformer,
    pe_goal: Tensor,
    pe_dummy: Tensor,
    pe_state: Tensor,
    masked: MaskedTokens,
    k: usize,
}

impl Encoder {
    pub fn new(c: &PcdtConfig, vb: VarBuilder) -> Result<Self> {
        let (k, h) = (c.k, c.hidden);
        let dummy = vb.get_with_hints((k, h), "dummy", Init::Randn { mean: 0.0, stdev: 0.02 })?;
        // Sinusoidal PE with interleaved sin/cos columns, base 10000, unscaled (METHOD.md §6.1;
        // the paper only says "sinusoidal").
        let pe = sinusoidal(PeKind::Interleaved, 1 + 2 * k, h, 1.0, vb.device())?;
        let (di, si): (Vec<usize>, Vec<usize>) = match c.encoder_layout {
            EncoderLayout::Blocks => ((1..=k).collect(), (k + 1..=2 * k).collect()),
            EncoderLayout::Interleaved => ((0..k).map(|i| 1 + 2 * i).collect(), (0..k).map(|i| 2 + 2 * i).collect()),
        };
        Ok(Self {
            goal_embed: linear(c.goal_dim, h, vb.pp("goal_embed"))?,
            state_embed: linear(c.observation_dim, h, vb.pp("state_embed"))?,
            dummy,
            tf: Transformer::new(&c.encoder_tf(), vb.pp("tf"))?,
            pe_goal: pe.narrow(0, 0, 1)?,
            pe_dummy: index_rows(&pe, &di)?,
            pe_state: index_rows(&pe, &si)?,
            masked: c.masked_tokens,
            k,
        })
    }

    /// `states` [B,k,obs], `keep` [B,k] (0/1 f32), `goals` [B,goal] → z [B,k,hidden].
    pub fn encode(&self, states: &Tensor, keep: &Tensor, goals: &Tensor, ctx: &mut Ctx) -> Result<Tensor> {
        let (b, k, _) = states.dims3()?;
        let h = self.dummy.dim(1)?;
        let g = self.goal_embed.forward(goals)?.unsqueeze(1)?.broadcast_add(&self.pe_goal)?;
        let e = (&self.dummy + &self.pe_dummy)?.unsqueeze(0)?.broadcast_as((b, k, h))?;
        let s = self.state_embed.forward(states)?;
        let (s, mask) = match self.masked {
            MaskedTokens::Drop => {
                let ones = Tensor::ones((b, 1 + k), DType::F32, states.device())?;
                (s.broadcast_add(&self.pe_state)?, Some(key_padding_mask(&Tensor::cat(&[&ones, keep], 1)?)?))
            }
            MaskedTokens::Zero => (s.broadcast_mul(&keep.unsqueeze(2)?)?.broadcast_add(&self.pe_state)?, None),
        };
        let x = Tensor::cat(&[&g, &e.contiguous()?, &s], 1)?;
        let y = self.tf.forward(&x, mask.as_ref(), ctx)?;
        y.narrow(1, 1, self.k)
    }

    /// z_i computed from a pass that sees only s_{≤i} (`latent_encoding = "causal"`).
    pub fn encode_causal(&self, states: &Tensor, keep: &Tensor, goals: &Tensor, ctx: &mut Ctx) -> Result<Tensor> {
        let (b, k, o) = states.dims3()?;
        let gd = goals.dim(1)?;
        let dev = states.device();
        let tril: Vec<f32> = (0..k * k).map(|x| if x % k <= x / k { 1.0 } else { 0.0 }).collect();
        let tril = Tensor::from_vec(tril, (1, k, k), dev)?;
        let s = states.unsqueeze(1)?.broadcast_as((b, k, k, o))?.contiguous()?.reshape((b * k, k, o))?;
        let kp = keep.unsqueeze(1)?.broadcast_mul(&tril)?.reshape((b * k, k))?;
        let g = goals.unsqueeze(1)?.broadcast_as((b, k, gd))?.contiguous()?.reshape((b * k, gd))?;
        let z = self.encode(&s, &kp, &g, ctx)?;
        let h = z.dim(2)?;
        let diag = Tensor::from_vec((0..k).map(|i| (i * k + i) as u32).collect::<Vec<_>>(), k, dev)?;
        z.reshape((b, k * k, h))?.index_select(&diag, 1)
    }
}

/// f_D: bidirectional transformer over the k codes and k+L mask tokens (METHOD.md §2, §6.3).
pub struct Decoder {
    /// The mask token M (`decoder.mask_token`, [hidden]).
    mask_token: Tensor,
    tf: Transformer,
    head: Linear,
    pe_code: Tensor,
    pe_target: Tensor,
    targets: usize,
}

impl Decoder {
    pub fn new(c: &PcdtConfig, vb: VarBuilder) -> Result<Self> {
        let (k, l, h) = (c.k, c.future_len, c.hidden);
        let pe = sinusoidal(PeKind::Interleaved, 2 * k + l, h, 1.0, vb.device())?;
        Ok(Self {
            mask_token: vb.get_with_hints(h, "mask_token", Init::Randn { mean: 0.0, stdev: 0.02 })?,
            tf: Transformer::new(&c.decoder_tf(), vb.pp("tf"))?,
            head: linear(h, c.observation_dim, vb.pp("head"))?,
            // z_i + pe_i; the state/future mask token at time t (0..k+L) gets pe_{k+t}
            // (METHOD.md §6.3). No goal and no states reach the decoder.
            pe_code: pe.narrow(0, 0, k)?,
            pe_target: pe.narrow(0, k, k + l)?,
            targets: k + l,
        })
    }

    /// z [B,k,hidden] → predicted states s_{t-k+1..t+L} [B,k+L,obs].
    pub fn decode(&self, z: &Tensor, ctx: &mut Ctx) -> Result<Tensor> {
        let (b, k, h) = z.dims3()?;
        let codes = z.broadcast_add(&self.pe_code)?;
        let m = self
            .pe_target
            .broadcast_add(&self.mask_token)?
            .unsqueeze(0)?
            .broadcast_as((b, self.targets, h))?
            .contiguous()?;
        let x = Tensor::cat(&[&codes, &m], 1)?;
        let y = self.tf.forward(&x, None, ctx)?;
        // Contiguous first: candle runs a strided input through a per-sample batched matmul.
        self.head.forward(&y.narrow(1, k, self.targets)?.contiguous()?)
    }
}

/// π_θ: causal transformer over (z_t, s_t[, a_t]) tokens with a tanh action head (METHOD.md §3).
pub struct Policy {
    state_embed: Linear,
    action_embed: Option<Linear>,
    latent_proj: Option<Linear>,
    goal_embed: Option<Linear>,
    embed_ln: Option<LayerNorm>,
    tf: Transformer,
    head: Linear,
    /// The sinusoidal encoding over token indices, or (`timestep_embedding: "learned"`) the
    /// learned table indexed by episode timestep.
    pe: Tensor,
    timestep_embed: Option<Embedding>,
    /// The Gaussian head's state-independent log-std, [act] (`action_head: "gaussian_nll"`).
    log_std: Option<Tensor>,
    /// The `mixture` head's component count (1 otherwise).
    components: usize,
    n: usize,
}

/// The Gaussian head's log-std is kept in this range (as SB3 / DT-style heads clamp it).
pub use augur_nn::mixture::LOG_STD_RANGE;

impl Policy {
    pub fn new(c: &PcdtConfig, vb: VarBuilder) -> Result<Self> {
        let ph = c.policy_hidden();
        let n = c.tokens_per_step();
        Ok(Self {
            state_embed: linear(c.observation_dim, ph, vb.pp("state_embed"))?,
            action_embed: if c.action_tokens { Some(linear(c.action_dim, ph, vb.pp("action_embed"))?) } else { None },
            latent_proj: if c.conditioning == Conditioning::Codes && c.latent_projection {
                Some(linear(c.hidden, ph, vb.pp("latent_proj"))?)
            } else {
                None
            },
            goal_embed: if c.conditioning == Conditioning::Goal {
                Some(linear(c.goal_dim, ph, vb.pp("goal_embed"))?)
            } else {
                None
            },
            embed_ln: if c.policy_embed_ln { Some(LayerNorm::new(ph, 1e-5, vb.pp("embed_ln"))?) } else { None },
            tf: Transformer::new(&c.policy_tf(), vb.pp("tf"))?,
            head: linear(ph, c.head_outputs(), vb.pp("head"))?,
            // 0.5 × [sin | cos] over the token index (METHOD.md §6.7), in place of DT's learned
            // timestep embedding (paper §IV-A).
            pe: sinusoidal(PeKind::Halves, n * c.k, ph, c.policy_pe_scale, vb.device())?,
            timestep_embed: match c.timestep_embedding {
                TimestepEmbedding::Sinusoidal => None,
                // DT's torch default for its Embedding: N(0, 1).
                TimestepEmbedding::Learned => {
                    let table = vb.get_with_hints(
                        (c.max_timestep, ph),
                        "timestep_embed.weight",
                        Init::Randn { mean: 0.0, stdev: 1.0 },
                    )?;
                    Some(Embedding::new(table, ph))
                }
            },
            log_std: match c.action_head {
                ActionHead::TanhMse | ActionHead::Mixture => None,
                ActionHead::GaussianNll => Some(vb.get_with_hints(c.action_dim, "log_std", Init::Const(0.0))?),
            },
            components: c.action_components(),
            n,
        })
    }

    /// The Gaussian head's log-std, clamped to [`LOG_STD_RANGE`] (`None`: the tanh/MSE head).
    pub fn log_std(&self) -> Result<Option<Tensor>> {
        self.log_std.as_ref().map(|l| l.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1)).transpose()
    }

    /// Whether `forward` needs episode timesteps.
    pub fn reads_timesteps(&self) -> bool {
        self.timestep_embed.is_some()
    }

    /// The per-step conditioning token in policy width: z (projected if configured) or
    /// Linear(goal) repeated over the window.
    pub fn condition(&self, z: Option<&Tensor>, goals: &Tensor, k: usize) -> Result<Tensor> {
        if let Some(g) = &self.goal_embed {
            let e = g.forward(goals)?;
            let (b, ph) = e.dims2()?;
            return e.unsqueeze(1)?.broadcast_as((b, k, ph))?.contiguous();
        }
        let z = z.ok_or_else(|| candle_core::Error::Msg("policy needs latent codes".into()))?;
        match &self.latent_proj {
            Some(p) => p.forward(z),
            None => Ok(z.clone()),
        }
    }

    /// The `mixture` head's raw output [.., C·(2·act+1)] as a mixture per position.
    pub fn mixture(&self, out: &Tensor) -> Result<GaussianMixture> {
        GaussianMixture::split(out, self.components)
    }

    /// `cond` [B,k,ph], `states` [B,k,obs], `actions` [B,k,act] (when action tokens are on),
    /// `timesteps` [B,k] u32 (learned timestep embedding), `valid` [B,k] → the head's raw output
    /// at every s_t token, [B,k,head_outputs] (before the tanh).
    pub fn head(
        &self,
        cond: &Tensor,
        states: &Tensor,
        actions: Option<&Tensor>,
        timesteps: Option<&Tensor>,
        valid: &Tensor,
        ctx: &mut Ctx,
    ) -> Result<Tensor> {
        let (b, k, _) = states.dims3()?;
        let ph = cond.dim(2)?;
        let mut toks = vec![cond.clone(), self.state_embed.forward(states)?];
        if let Some(ae) = &self.action_embed {
            let a = actions.ok_or_else(|| candle_core::Error::Msg("policy needs actions".into()))?;
            toks.push(ae.forward(a)?);
        }
        let t = self.n * k;
        let x = Tensor::stack(&toks, 2)?; // [B, k, n, ph]
        let x = match &self.timestep_embed {
            None => x.reshape((b, t, ph))?.broadcast_add(&self.pe)?,
            Some(e) => {
                let ts = timesteps.ok_or_else(|| candle_core::Error::Msg("policy needs timesteps".into()))?;
                x.broadcast_add(&e.forward(ts)?.unsqueeze(2)?)?.reshape((b, t, ph))?
            }
        };
        let x = match &self.embed_ln {
            Some(ln) => ln.forward(&x)?,
            None => x,
        };
        let keep = valid.unsqueeze(2)?.broadcast_as((b, k, self.n))?.contiguous()?.reshape((b, t))?;
        let mask = causal_mask(t, states.device())?.broadcast_add(&key_padding_mask(&keep)?)?;
        let y = self.tf.forward(&x, Some(&mask), ctx)?;
        let s_out = y.reshape((b, k, self.n, ph))?.narrow(2, 1, 1)?.squeeze(2)?;
        self.head.forward(&s_out.contiguous()?)
    }
}

/// The encoder's codes for the policy, per `latent_encoding`.
pub fn latents(
    enc: &Encoder,
    mode: LatentEncoding,
    states: &Tensor,
    keep: &Tensor,
    goals: &Tensor,
    ctx: &mut Ctx,
) -> Result<Tensor> {
    match mode {
        LatentEncoding::Window => enc.encode(states, keep, goals, ctx),
        LatentEncoding::Causal => enc.encode_causal(states, keep, goals, ctx),
    }
}
