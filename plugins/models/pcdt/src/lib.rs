//! PCDT — "Predictive Coding for Decision Transformer" (Luu, Lee and Yoo, arXiv:2410.03408) as an
//! augur model plugin (model id `pcdt`), in candle on [`augur_nn`].
//!
//! Two phases, in order (see `describe`):
//! 1. `autoencoder`: a bidirectional encoder over `[g, E_1..E_k, s_{t-k+1..t}]` (goal and state
//!    linear embeddings, learned dummy tokens E, sinusoidal PE) whose outputs at the dummy
//!    positions are the codes z; a 1-layer bidirectional decoder over the codes and mask tokens
//!    reconstructs the k states and predicts the L future states; MSE over both with padding
//!    excluded (METHOD.md §2, Eq. 3). Adam 1e-4, gradient clip 1.0.
//! 2. `policy`: a causal GPT over `(z_t, s_t, a_t)` tokens, tanh action head, BC MSE; z comes
//!    from the frozen encoder in eval mode with a stop-gradient (METHOD.md §3, Eq. 2). Adam 1e-4.
//!
//! The host's sampler draws the masks (`keep`), windows and goals; the model only honours
//! `keep` and `valid` (METHOD.md §6.4 and §7 "mask sampling" are the sampler's business).
//!
//! # Config keys (defaults = paper; options = released code, METHOD.md §6/§7)
//!
//! | key | default | option (reference) |
//! |---|---|---|
//! | `observation_dim`, `action_dim`, `goal_dim` | required | |
//! | `device` / `seed` | `"cpu"` / 0 | `"cuda"` (crate feature `cuda`) |
//! | `k` | 10 | 5 Kitchen, 3 Sawyer (§4) |
//! | `L` | 100 | 40 / 8 (§4); 180 released AntMaze (§6.8); 0 = history-only `mae_h` (§6.9) |
//! | `hidden` | 256 | (§4) |
//! | `encoder_layers` / `decoder_layers` / `ae_heads` | 2 / 1 / 4 | (§4) |
//! | `ae_ff` | null = 4·hidden | released 1024 (§6.1; paper silent) |
//! | `ae_dropout` | 0.1 | released 0.1 (§6.1; paper silent) |
//! | `masked_tokens` | `"drop"` (paper/MAE, §2) | `"zero"`: zeroed, PE kept (§6.2 `padding_zeros`) |
//! | `encoder_layout` | `"blocks"` `[g, E.., s..]` (§2) | `"interleaved"` PE indices (§6.1) |
//! | `ae_lr` / `ae_grad_clip` | 1e-4 / 1.0 | (§4, §6.4) |
//! | `ae_loss_dims` | null: the loss covers every state dim (Eq. 3) | a list of state dims: the loss covers only those (not in the paper; the other dims' predictions are then untrained) |
//! | `policy_hidden` | null = hidden | needs `latent_projection` if different |
//! | `policy_layers` / `policy_heads` / `policy_dropout` | 4 / 1 / 0.1 | 3/0.1 medium-diverse, 5/0.05 Kitchen (§4, §7) |
//! | `policy_ff` | null = 4·policy_hidden | (§6.7) |
//! | `policy_norm` / `policy_final_norm` | `"post"` / false (released, §6.7; paper silent) | `"pre"` / true (GPT-2) |
//! | `policy_embed_ln` / `policy_pe_scale` | true / 0.5 (released, §6.7) | |
//! | `action_tokens` | true (paper, §3) | false = `(z_t, s_t)` tokens (§6.6 `action_condition`) |
//! | `latent_projection` | false (released: z enters unprojected, §6.7) | true: Linear(hidden → policy_hidden) |
//! | `conditioning` | `"codes"` | `"goal"`: Linear(goal), DT_G-like (§6.9 `goal_condition`) |
//! | `latent_encoding` | `"window"` (faithful, §6.10) | `"causal"`: z_i sees only s_{≤i} (§7) |
//! | `policy_loss` | `"all"` positions (§6.7, §6.10) | `"last"` position only (§7) |
//! | `encoder_dropout_in_policy` | false (eval mode, §7) | true: dropout active (§6.13) |
//! | `policy_optimizer` / `policy_lr` / `policy_weight_decay` | `"adam"` / 1e-4 / null (0; 1e-4 for AdamW) | `"adamw"` + 1e-4 (§6.14) |
//! | `policy_grad_clip` | null (none, §6.14) | |
//! | `policy_ema` | null (none; paper and released code) | a decay in (0, 1): act with a moving average of the policy's weights (not in the paper) |
//! | `action_head` | `"tanh_mse"` (DT, released code; §3) | `"gaussian_nll"`: tanh mean, learned state-independent log-std, full NLL (§7); `"mixture"`: a mixture of Gaussians, acts with the most probable component's mean (not in the paper) |
//! | `action_components` | null (5 for `"mixture"`) | the mixture's component count; refused with another head |
//! | `mixture_act` | null (`"sample"` for `"mixture"`: a component drawn by weight, its mean) | `"mode"`: the most probable component's mean |
//! | `timestep_embedding` / `max_timestep` | `"sinusoidal"` over token index (paper §IV-A) / 1000 | `"learned"`: DT's embedding of the episode timestep (§7 `use_pe_as_timestep`) |
//!
//! Choices where the paper is silent follow the released code (METHOD.md §7): encoder PE is
//! interleaved sin/cos (§6.1), encoder/decoder blocks are pre-LN with GELU and a final LN
//! (§6.1, §6.3), the decoder head is Linear(hidden → obs) at the mask positions (§6.3), and the
//! reconstruction/prediction loss is normalised per valid element (§6.4).
//!
//! Not implemented here (the host's work): mask/goal sampling and state normalisation (per
//! `state_normalization`).

pub mod config;
pub mod net;
pub mod presets;

pub use config::{
    ActionHead, Conditioning, EncoderLayout, LatentEncoding, MaskedTokens, MixtureAct, PcdtConfig, PolicyLoss,
    TimestepEmbedding,
};

use augur_nn::{CandleModel, Ctx, Inputs, LayerNorm, Loss, Net, PhaseOptimizer, linear_params};
use augur_plugin::fields::{self, predictions};
use augur_plugin::serde_json::{self, Value};
use augur_plugin::spec::Dim;
use augur_plugin::{FieldSpec, Model, ModelDescription, ModelRegistration, PhaseSpec, Result, Rng};
use candle_core::{D, DType, Tensor};
use candle_nn::VarBuilder;
use net::{Decoder, Encoder, Policy, latents};

pub const MODEL_ID: &str = "pcdt";
pub const PHASE_AUTOENCODER: &str = "autoencoder";
pub const PHASE_POLICY: &str = "policy";

/// The PCDT networks and their config.
pub struct Pcdt {
    pub config: PcdtConfig,
    pub encoder: Encoder,
    pub decoder: Decoder,
    pub policy: Policy,
    /// `ae_loss_dims` as an index tensor (None: the loss covers every dim).
    loss_dims: Option<Tensor>,
}

/// Keeps the act draws apart from the streams `seed` also seeds (initialisation, dropout).
const ACT_STREAM: u64 = 0x6d69_7874_7572_6521;

/// One U(0, 1) draw per context row for the mixture head's component, a function of the seed
/// and the row's values alone. So acting stays a pure function of the context: the same
/// evaluation gives the same actions however its episodes are batched or interleaved, and
/// asking twice for one step's action gives one answer; a new step (new states) draws anew.
fn context_draws(seed: u64, rows: &[&Tensor]) -> Result<Vec<f64>> {
    let b = rows.first().map(|t| t.dim(0)).transpose()?.unwrap_or(0);
    let mut hashes = vec![seed ^ ACT_STREAM; b];
    for t in rows {
        let flat = t.flatten_from(1)?.to_dtype(DType::F32)?.to_vec2::<f32>()?;
        for (h, row) in hashes.iter_mut().zip(&flat) {
            for x in row {
                // FNV-1a over the values' bits, then a full mix by the SDK's generator.
                *h = (*h ^ x.to_bits() as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    Ok(hashes.into_iter().map(|h| Rng::new(h).next_f64()).collect())
}

/// Parameter counts per component (`encoder`, `decoder`, `policy`, `total`) for a config, by
/// formula (the test checks it against the built model and a hand computation).
pub fn parameter_counts(c: &PcdtConfig) -> Vec<(String, usize)> {
    let (h, ph, k) = (c.hidden, c.policy_hidden(), c.k);
    let encoder = linear_params(c.goal_dim, h) + linear_params(c.observation_dim, h) + k * h + c.encoder_tf().params();
    let decoder = h + c.decoder_tf().params() + linear_params(h, c.observation_dim);
    let mut policy =
        linear_params(c.observation_dim, ph) + c.policy_tf().params() + linear_params(ph, c.head_outputs());
    if c.action_tokens {
        policy += linear_params(c.action_dim, ph);
    }
    if c.conditioning == Conditioning::Codes && c.latent_projection {
        policy += linear_params(h, ph);
    }
    if c.conditioning == Conditioning::Goal {
        policy += linear_params(c.goal_dim, ph);
    }
    if c.policy_embed_ln {
        policy += LayerNorm::params(ph);
    }
    if c.timestep_embedding == TimestepEmbedding::Learned {
        policy += c.max_timestep * ph;
    }
    if c.action_head == ActionHead::GaussianNll {
        policy += c.action_dim;
    }
    vec![
        ("encoder".into(), encoder),
        ("decoder".into(), decoder),
        ("policy".into(), policy),
        ("total".into(), encoder + decoder + policy),
    ]
}

fn sym(s: &str) -> Dim {
    Dim::Symbol(s.into())
}

fn field(name: &str, dtype: &str, shape: &[&str], description: &str) -> FieldSpec {
    FieldSpec {
        name: name.into(),
        dtype: dtype.into(),
        shape: shape.iter().map(|s| sym(s)).collect(),
        description: description.into(),
    }
}

impl Pcdt {
    pub fn new(config: PcdtConfig, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            encoder: Encoder::new(&config, vb.pp("encoder"))?,
            decoder: Decoder::new(&config, vb.pp("decoder"))?,
            policy: Policy::new(&config, vb.pp("policy"))?,
            loss_dims: match &config.ae_loss_dims {
                Some(d) => {
                    Some(Tensor::from_vec(d.iter().map(|&i| i as u32).collect::<Vec<_>>(), d.len(), vb.device())?)
                }
                None => None,
            },
            config,
        })
    }

    fn dims(&self) -> (usize, usize, usize, usize, usize) {
        let c = &self.config;
        (c.k, c.future_len, c.observation_dim, c.action_dim, c.goal_dim)
    }

    /// states, valid, goals, [B] from a batch; `keep` is `keep ∧ valid` when `with_keep`.
    fn window(&self, x: &Inputs, with_keep: bool) -> Result<(usize, Tensor, Tensor, Tensor, Tensor)> {
        let (k, _, o, _, g) = self.dims();
        let b = x.leading_dim(fields::STATES)?;
        let states = x.f32(fields::STATES, &[b, k, o])?;
        let valid = x.mask(fields::VALID, &[b, k])?;
        let keep = if with_keep { (x.mask(fields::KEEP, &[b, k])? * &valid)? } else { valid.clone() };
        let goals = x.f32(fields::GOALS, &[b, g])?;
        Ok((b, states, valid, keep, goals))
    }

    /// Episode timesteps as u32 indices into the learned table (clamped to its last row), when
    /// the policy embeds them.
    fn timesteps(&self, x: &Inputs, b: usize) -> Result<Option<Tensor>> {
        if !self.policy.reads_timesteps() {
            return Ok(None);
        }
        let k = self.config.k;
        let t = x.i64(fields::TIMESTEPS, &[b, k])?.flatten_all()?.to_vec1::<i64>()?;
        let max = self.config.max_timestep as i64 - 1;
        let v: Vec<u32> = t.iter().map(|&t| t.clamp(0, max) as u32).collect();
        Ok(Some(Tensor::from_vec(v, (b, k), x.device())?))
    }

    fn actions(&self, x: &Inputs, b: usize) -> Result<Option<Tensor>> {
        let (k, _, _, a, _) = self.dims();
        if self.config.action_tokens { Ok(Some(x.f32(fields::ACTIONS, &[b, k, a])?)) } else { Ok(None) }
    }

    /// The policy's conditioning tokens for a window, from the frozen encoder (stop-gradient).
    fn condition(
        &self,
        states: &Tensor,
        keep: &Tensor,
        goals: &Tensor,
        ctx: &mut Ctx,
    ) -> Result<(Tensor, Option<Tensor>)> {
        let c = &self.config;
        let z = match c.conditioning {
            Conditioning::Goal => None,
            Conditioning::Codes => Some(latents(&self.encoder, c.latent_encoding, states, keep, goals, ctx)?.detach()),
        };
        Ok((self.policy.condition(z.as_ref(), goals, c.k)?, z))
    }

    fn autoencoder_loss(&self, x: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        let (k, l, o, _, _) = self.dims();
        let (b, states, valid, keep, goals) = self.window(x, true)?;
        let z = self.encoder.encode(&states, &keep, &goals, ctx)?;
        let pred = self.decoder.decode(&z, ctx)?;
        let (target, w) = if l > 0 {
            let fut = x.f32(fields::FUTURE_STATES, &[b, l, o])?;
            let fv = x.mask(fields::FUTURE_VALID, &[b, l])?;
            (Tensor::cat(&[&states, &fut], 1)?, Tensor::cat(&[&valid, &fv], 1)?)
        } else {
            (states, valid)
        };
        // Eq. 3 over s_{t-k+1..t+L}; padding excluded, normalised per valid element (§6.4).
        // `ae_loss_dims` (not in the paper) restricts it to some state dims.
        if let Some(d) = self.config.ae_loss_dims.iter().flatten().find(|d| **d >= o) {
            return Err(augur_plugin::Error::invalid(format!(
                "pcdt: 'ae_loss_dims' has {d}, but states have {o} dims (0..{o})"
            )));
        }
        let (pred, target, o) = match &self.loss_dims {
            Some(idx) => (pred.index_select(idx, 2)?, target.index_select(idx, 2)?, idx.dim(0)?),
            None => (pred, target, o),
        };
        let se = (pred - &target)?.sqr()?.sum(D::Minus1)?; // [B, k+L]
        let wse = (&se * &w)?;
        let denom = (w.sum_all()?.to_scalar::<f32>()? as f64).max(1.0) * o as f64;
        let loss = (wse.sum_all()? / denom)?;
        let part = |from: usize, len: usize| -> Result<f64> {
            if len == 0 {
                return Ok(0.0);
            }
            let n = (w.narrow(1, from, len)?.sum_all()?.to_scalar::<f32>()? as f64).max(1.0) * o as f64;
            Ok(wse.narrow(1, from, len)?.sum_all()?.to_scalar::<f32>()? as f64 / n)
        };
        let metrics = vec![("reconstruction_mse".into(), part(0, k)?), ("future_mse".into(), part(k, l)?)];
        Ok(Loss { loss, metrics })
    }

    fn policy_loss(&self, x: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        let (k, _, _, a, _) = self.dims();
        // Stage 2 encodes the whole unmasked window (Algorithm 1; released DT.py:313-314), so
        // `keep` is not read here.
        let (b, states, valid, keep, goals) = self.window(x, false)?;
        let target = x.f32(fields::ACTIONS, &[b, k, a])?;
        let (cond, _) = if self.config.encoder_dropout_in_policy {
            self.condition(&states, &keep, &goals, &mut ctx.reborrow())?
        } else {
            self.condition(&states, &keep, &goals, &mut Ctx::eval())?
        };
        let acts = self.actions(x, b)?;
        let ts = self.timesteps(x, b)?;
        let out = self.policy.head(&cond, &states, acts.as_ref(), ts.as_ref(), &valid, ctx)?;
        let w = match self.config.policy_loss {
            PolicyLoss::All => valid,
            PolicyLoss::Last => {
                let last = Tensor::cat(
                    &[
                        Tensor::zeros((b, k - 1), DType::F32, x.device())?,
                        Tensor::ones((b, 1), DType::F32, x.device())?,
                    ],
                    1,
                )?;
                (valid * last)?
            }
        };
        let n = (w.sum_all()?.to_scalar::<f32>()? as f64).max(1.0);
        if self.config.action_head == ActionHead::Mixture {
            // −log Σ_c π_c N(a; μ_c, σ_c²) (Eq. 2 with a mixture for p), averaged over the valid
            // positions.
            let mix = self.policy.mixture(&out)?;
            let nll = ((mix.log_likelihood(&target)? * &w)?.sum_all()? * (-1.0 / n))?;
            let mode_err = (mix.mode()? - &target)?.sqr()?.sum(D::Minus1)?;
            let mse = (mode_err * &w)?.sum_all()?.to_scalar::<f32>()? as f64 / (n * a as f64);
            let metrics = vec![
                ("action_mse".into(), mse),
                ("log_std_mean".into(), mix.log_std.mean_all()?.to_scalar::<f32>()? as f64),
            ];
            return Ok(Loss { loss: nll, metrics });
        }
        let pred = out.tanh()?;
        let err = (pred - &target)?;
        let se = err.sqr()?.sum(D::Minus1)?; // [B, k]
        let mse = ((&se * &w)?.sum_all()? / (n * a as f64))?;
        match self.policy.log_std()? {
            None => Ok(Loss { loss: mse, metrics: vec![] }),
            Some(log_std) => {
                // −log N(a; μ, σ²): ½ Σ_d ((a − μ)/σ)² + Σ_d log σ + (act/2) log 2π, averaged
                // over the valid positions (Eq. 2); the last two terms are the same at every one.
                let inv_var = log_std.affine(-2.0, 0.0)?.exp()?;
                let z2 = err.sqr()?.broadcast_mul(&inv_var)?.sum(D::Minus1)?; // [B, k]
                let quad = ((z2 * &w)?.sum_all()? * (0.5 / n))?;
                let log_norm = (log_std.sum_all()? + 0.5 * a as f64 * (2.0 * std::f64::consts::PI).ln())?;
                let nll = (quad + log_norm)?;
                let metrics = vec![
                    ("action_mse".into(), mse.to_scalar::<f32>()? as f64),
                    ("log_std_mean".into(), log_std.mean_all()?.to_scalar::<f32>()? as f64),
                ];
                Ok(Loss { loss: nll, metrics })
            }
        }
    }

    fn act_all(&self, x: &Inputs) -> Result<(Tensor, Option<Tensor>, Tensor)> {
        let (b, states, valid, keep, goals) = self.window(x, true)?;
        let (cond, z) = self.condition(&states, &keep, &goals, &mut Ctx::eval())?;
        let acts = self.actions(x, b)?;
        let ts = self.timesteps(x, b)?;
        let out = self.policy.head(&cond, &states, acts.as_ref(), ts.as_ref(), &valid, &mut Ctx::eval())?;
        let k = self.config.k;
        let last = out.narrow(1, k - 1, 1)?.squeeze(1)?;
        let action = match (self.config.action_head, self.config.mixture_act) {
            (ActionHead::Mixture, Some(MixtureAct::Mode)) => self.policy.mixture(&last)?.mode()?,
            (ActionHead::Mixture, _) => {
                // a_t, the context's last action, is not an input (it is not taken yet).
                let earlier = match &acts {
                    Some(a) if k > 1 => Some(a.narrow(1, 0, k - 1)?),
                    _ => None,
                };
                let mut rows = vec![&states, &goals, &valid];
                rows.extend(earlier.as_ref());
                let u = context_draws(self.config.seed, &rows)?;
                self.policy.mixture(&last)?.sample_mean(&u)?
            }
            (ActionHead::TanhMse | ActionHead::GaussianNll, _) => last.tanh()?,
        };
        Ok((action, z, keep))
    }
}

impl Net for Pcdt {
    fn describe(&self) -> ModelDescription {
        let c = &self.config;
        let window = vec![
            field(fields::STATES, "f32", &["B", "k", "observation_dim"], "states s_{t-k+1..t}"),
            field(fields::VALID, "bool", &["B", "k"], "real (not padding) history positions"),
            field(fields::KEEP, "bool", &["B", "k"], "states shown to the encoder after masking (⊆ valid)"),
            field(fields::GOALS, "f32", &["B", "goal_dim"], "goal g"),
        ];
        let mut ae = window.clone();
        if c.future_len > 0 {
            ae.push(field(fields::FUTURE_STATES, "f32", &["B", "L", "observation_dim"], "targets s_{t+1..t+L}"));
            ae.push(field(fields::FUTURE_VALID, "bool", &["B", "L"], "real future positions"));
        }
        let mut pol: Vec<FieldSpec> = window.iter().filter(|f| f.name != fields::KEEP).cloned().collect();
        pol.push(field(
            fields::ACTIONS,
            "f32",
            &["B", "k", "action_dim"],
            "behaviour actions a_{t-k+1..t} (BC targets)",
        ));
        if c.timestep_embedding == TimestepEmbedding::Learned {
            pol.push(field(fields::TIMESTEPS, "i64", &["B", "k"], "episode time index (learned timestep embedding)"));
        }
        let mut context = window;
        if c.timestep_embedding == TimestepEmbedding::Learned {
            context.push(field(
                fields::TIMESTEPS,
                "i64",
                &["B", "k"],
                "episode time index (learned timestep embedding)",
            ));
        }
        if c.action_tokens {
            context.push(field(
                fields::ACTIONS,
                "f32",
                &["B", "k", "action_dim"],
                "previous actions; the last (a_t) is ignored",
            ));
        }
        let mut phases = vec![];
        if c.conditioning == Conditioning::Codes {
            phases.push(PhaseSpec { name: PHASE_AUTOENCODER.into(), fields: ae });
        }
        phases.push(PhaseSpec { name: PHASE_POLICY.into(), fields: pol });
        let mut predictions = vec![];
        if c.future_len > 0 {
            predictions.push(field(
                predictions::FUTURE_STATES,
                "f32",
                &["B", "L", "observation_dim"],
                "decoder's predicted future states",
            ));
        }
        predictions.push(field(
            predictions::RECONSTRUCTION,
            "f32",
            &["B", "k", "observation_dim"],
            "decoder's reconstructed history",
        ));
        predictions.push(field(predictions::LATENTS, "f32", &["B", "k", "hidden"], "codes z"));
        predictions.push(field(predictions::ACTION, "f32", &["B", "action_dim"], "the action at step t"));
        ModelDescription {
            parameters: Default::default(),
            id: MODEL_ID.into(),
            phases,
            context,
            predictions,
            observation_dim: c.observation_dim,
            action_dim: c.action_dim,
            config: serde_json::to_value(c).unwrap_or(Value::Null),
            context_length: Some(c.k),
            horizon: Some(c.future_len),
            device: Some(c.device.clone()),
            state_normalization: Some(c.state_normalization),
            aliases: presets::aliases(),
            presets: presets::presets(),
        }
    }

    fn optimizers(&self) -> Vec<PhaseOptimizer> {
        let c = &self.config;
        let mut out = vec![];
        if c.conditioning == Conditioning::Codes {
            out.push(PhaseOptimizer {
                phase: PHASE_AUTOENCODER.into(),
                var_prefixes: vec!["encoder.".into(), "decoder.".into()],
                config: c.ae_optim(),
            });
        }
        // Only the policy's parameters: the encoder stays frozen in stage 2 (Eq. 2).
        out.push(PhaseOptimizer {
            phase: PHASE_POLICY.into(),
            var_prefixes: vec!["policy.".into()],
            config: c.policy_optim(),
        });
        out
    }

    fn loss(&self, phase: &str, batch: &Inputs, ctx: &mut Ctx) -> Result<Loss> {
        match phase {
            PHASE_AUTOENCODER => self.autoencoder_loss(batch, ctx),
            PHASE_POLICY => self.policy_loss(batch, ctx),
            other => Err(augur_plugin::Error::invalid(format!("unknown phase '{other}'"))),
        }
    }

    fn act(&self, context: &Inputs) -> Result<Tensor> {
        Ok(self.act_all(context)?.0)
    }

    fn predict(&self, context: &Inputs) -> Result<Vec<(String, Tensor)>> {
        let (action, z, keep) = self.act_all(context)?;
        let z = match z {
            Some(z) => z,
            None => {
                // Goal conditioning: the encoder is untrained, but still report its codes.
                let (_, states, _, _, goals) = self.window(context, true)?;
                self.encoder.encode(&states, &keep, &goals, &mut Ctx::eval())?
            }
        };
        let pred = self.decoder.decode(&z, &mut Ctx::eval())?;
        let (k, l) = (self.config.k, self.config.future_len);
        let mut out = vec![];
        if l > 0 {
            out.push((predictions::FUTURE_STATES.to_string(), pred.narrow(1, k, l)?));
        }
        out.push((predictions::RECONSTRUCTION.to_string(), pred.narrow(1, 0, k)?));
        out.push((predictions::LATENTS.to_string(), z));
        out.push((predictions::ACTION.to_string(), action));
        Ok(out)
    }
}

/// Builds the model (also usable from Rust, e.g. tests and `augur model info`).
pub fn build(config: &Value) -> Result<CandleModel<Pcdt>> {
    augur_nn::alloc::tune_allocator();
    let c = PcdtConfig::from_json(MODEL_ID, config)?;
    let device = augur_nn::device_from_name(&c.device)?;
    let seed = c.seed;
    CandleModel::new(MODEL_ID, device, seed, move |vb| Pcdt::new(c, vb))
}

fn create(_id: &str, config: &Value) -> Result<Box<dyn Model>> {
    Ok(Box::new(build(config)?))
}

augur_plugin::export_plugin! {
    name: "augur-model-pcdt",
    version: env!("CARGO_PKG_VERSION"),
    envs: [],
    models: [ModelRegistration::new(MODEL_ID, "PCDT: predictive-coding trajectory autoencoder + causal transformer policy (arXiv:2410.03408)", create)],
}
