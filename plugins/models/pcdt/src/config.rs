//! PCDT's JSON config. Defaults follow the paper (METHOD.md §4, §7); every released-code
//! difference that concerns the model is an option (see the crate docs for the list).

use augur_nn::{OptimConfig, OptimKind};
use augur_plugin::serde_json::Value;
use augur_plugin::{Error, Result};
use serde::{Deserialize, Serialize};

/// How states hidden by `keep` reach the encoder (METHOD.md §2 "Masking", §6.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskedTokens {
    /// Paper / MAE: masked states are not encoder inputs (implemented as key-padding: no token
    /// attends to them, which is exactly equivalent to removing them).
    Drop,
    /// Released code `padding_zeros=True`: the state embedding is zeroed, its positional
    /// encoding is kept and it takes part in attention.
    Zero,
}

/// Positional indices of the encoder tokens (METHOD.md §2 "Encoder input", §6.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EncoderLayout {
    /// Paper: `[g, E_1..E_k, s_1..s_k]` → g: pe[0], E_i: pe[1+i], s_i: pe[1+k+i].
    Blocks,
    /// Released code: `[g, E_0, s_0, E_1, s_1, …]` → g: pe[0], E_i: pe[1+2i], s_i: pe[2+2i].
    /// (Bidirectional attention is permutation-equivariant, so only the indices matter.)
    Interleaved,
}

/// What the policy conditions on (METHOD.md §3, §6.9).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Conditioning {
    /// PCDT: the frozen encoder's codes z.
    Codes,
    /// Released Kitchen launcher `goal_condition=True`: Linear(goal) repeated over time, no
    /// encoder (a DT_G-like model; only the `policy` phase is trained).
    Goal,
}

/// How z is computed for the policy (METHOD.md §6.10, §7 "window leakage").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LatentEncoding {
    /// Paper and released code: one encoder pass over the whole window, z_i sees s_{>i}.
    Window,
    /// z_i from an encoder pass that sees only s_{≤i} of the window (k passes).
    Causal,
}

/// Which positions the BC loss covers (METHOD.md §6.7, §6.10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyLoss {
    /// Every valid position of the window (paper Eq. 2 sum, released code).
    All,
    /// Only the current step t (the last position).
    Last,
}

/// The policy's action head and BC loss (METHOD.md §3: the paper writes Eq. 2 as a negative
/// log-likelihood without naming the distribution).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionHead {
    /// DT and the released code: a deterministic tanh head trained with MSE (a fixed-variance
    /// Gaussian NLL up to constants).
    TanhMse,
    /// A diagonal Gaussian with the tanh output as its mean and a learned, state-independent
    /// log-std, trained with the full NLL; acting uses the mean.
    GaussianNll,
    /// A mixture of `action_components` diagonal Gaussians (tanh means, state-dependent
    /// log-stds, softmax weights), trained with the mixture's NLL; acting uses the mean of the
    /// most probable component. Where the data continue in several ways from one state (a
    /// Kitchen arm after two subtasks goes on to any of five), one Gaussian's mean lies between
    /// them and the arm stalls; a mixture keeps each continuation and commits to one.
    Mixture,
}

/// How the `mixture` head picks an action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MixtureAct {
    /// The mean of a component drawn by weight each step (robomimic's GMM, with σ → 0); the
    /// draw is a hash of `seed` and the context, so acting stays a function of the context.
    Sample,
    /// The mean of the most probable component: deterministic, but a component that holds
    /// still (as the data do just before a grasp) can win every step and the arm stops for good.
    Mode,
}

/// Components of the `mixture` head when `action_components` is null (robomimic's GMM default).
pub const DEFAULT_ACTION_COMPONENTS: usize = 5;

/// Where the policy's tokens get their time (paper §IV-A).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimestepEmbedding {
    /// Paper: sinusoidal encoding over the token index, instead of DT's learned embedding.
    Sinusoidal,
    /// DT's learned embedding of the episode timestep, added to each token of that step (the
    /// released code's `use_pe_as_timestep` switch); reads the `timesteps` field.
    Learned,
}

augur_nn::serde_defaults! {
    d_device: String = "cpu".into();
    d_k: usize = 10;
    d_l: usize = 100;
    d_hidden: usize = 256;
    d_enc_layers: usize = 2;
    d_one: usize = 1;
    d_heads: usize = 4;
    d_dropout: f32 = 0.1;
    d_lr: f64 = 1e-4;
    d_clip: Option<f64> = Some(1.0);
    d_policy_layers: usize = 4;
    d_true: bool = true;
    d_half: f64 = 0.5;
    d_masked: MaskedTokens = MaskedTokens::Drop;
    d_layout: EncoderLayout = EncoderLayout::Blocks;
    d_cond: Conditioning = Conditioning::Codes;
    d_latent: LatentEncoding = LatentEncoding::Window;
    d_loss: PolicyLoss = PolicyLoss::All;
    d_post: augur_nn::NormPlacement = augur_nn::NormPlacement::Post;
    d_adam: OptimKind = OptimKind::Adam;
    d_head: ActionHead = ActionHead::TanhMse;
    d_timestep: TimestepEmbedding = TimestepEmbedding::Sinusoidal;
    d_max_t: usize = 1000;
}

/// The state normalisation PCDT asks the host for (config key `state_normalization`): the host
/// normalises states and state-valued goals by the dataset's per-dimension mean/std, keeps the
/// statistics in the checkpoint and maps predicted future states back to raw units. Raw states
/// are the default (METHOD.md §7: normalisation "none"; mean/std is the §7 option).
pub use augur_plugin::StateNormalization;

fn d_no_normalization() -> StateNormalization {
    StateNormalization::None
}

/// Every key, its default and the reference section behind it are listed in the crate docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PcdtConfig {
    pub observation_dim: usize,
    pub action_dim: usize,
    pub goal_dim: usize,
    /// Accepted (the host may pass it) and ignored.
    #[serde(default, skip_serializing)]
    pub env_spec: Option<Value>,
    #[serde(default = "d_device")]
    pub device: String,
    #[serde(default)]
    pub seed: u64,
    /// History length k (paper: 10 AntMaze, 5 Kitchen, 3 Sawyer).
    #[serde(default = "d_k")]
    pub k: usize,
    /// Future length L (paper: 100 AntMaze, 40 Kitchen, 8 Sawyer; released AntMaze 180;
    /// 0 = reconstruction only, the released Kitchen `mae_h`).
    #[serde(rename = "L", default = "d_l")]
    pub future_len: usize,
    /// Width of the autoencoder (and, by default, the policy).
    #[serde(default = "d_hidden")]
    pub hidden: usize,

    #[serde(default = "d_enc_layers")]
    pub encoder_layers: usize,
    #[serde(default = "d_one")]
    pub decoder_layers: usize,
    #[serde(default = "d_heads")]
    pub ae_heads: usize,
    /// Feed-forward width of encoder/decoder blocks (null = 4·hidden, released 1024).
    #[serde(default)]
    pub ae_ff: Option<usize>,
    #[serde(default = "d_dropout")]
    pub ae_dropout: f32,
    #[serde(default = "d_masked")]
    pub masked_tokens: MaskedTokens,
    #[serde(default = "d_layout")]
    pub encoder_layout: EncoderLayout,
    #[serde(default = "d_lr")]
    pub ae_lr: f64,
    #[serde(default = "d_clip")]
    pub ae_grad_clip: Option<f64>,
    /// State dims the autoencoder's loss covers (null: all of them, as the paper's Eq. 3). Not
    /// one of the paper's knobs: on AntMaze all but the torso's xy are a gait that decorrelates
    /// within a few steps, and weighing them equally leaves the codes' position coarse.
    #[serde(default)]
    pub ae_loss_dims: Option<Vec<usize>>,

    /// Policy width (null = hidden).
    #[serde(default)]
    pub policy_hidden: Option<usize>,
    #[serde(default = "d_policy_layers")]
    pub policy_layers: usize,
    #[serde(default = "d_one")]
    pub policy_heads: usize,
    #[serde(default)]
    pub policy_ff: Option<usize>,
    #[serde(default = "d_dropout")]
    pub policy_dropout: f32,
    #[serde(default = "d_post")]
    pub policy_norm: augur_nn::NormPlacement,
    #[serde(default)]
    pub policy_final_norm: bool,
    #[serde(default = "d_true")]
    pub policy_embed_ln: bool,
    #[serde(default = "d_half")]
    pub policy_pe_scale: f64,
    #[serde(default = "d_true")]
    pub action_tokens: bool,
    #[serde(default)]
    pub latent_projection: bool,
    #[serde(default = "d_cond")]
    pub conditioning: Conditioning,
    #[serde(default = "d_latent")]
    pub latent_encoding: LatentEncoding,
    #[serde(default = "d_loss")]
    pub policy_loss: PolicyLoss,
    #[serde(default)]
    pub encoder_dropout_in_policy: bool,
    #[serde(default = "d_adam")]
    pub policy_optimizer: OptimKind,
    #[serde(default = "d_lr")]
    pub policy_lr: f64,
    /// null = 0 for Adam, 1e-4 for AdamW (the released value, METHOD.md §6.14).
    #[serde(default)]
    pub policy_weight_decay: Option<f64>,
    #[serde(default)]
    pub policy_grad_clip: Option<f64>,
    /// Decay of a moving average of the policy's weights, used for acting (null: none, as the
    /// paper and the released code). Not one of the paper's knobs: it steadies a policy whose
    /// closed-loop score swings from checkpoint to checkpoint.
    #[serde(default)]
    pub policy_ema: Option<f64>,
    #[serde(default = "d_head")]
    pub action_head: ActionHead,
    /// Components of the `mixture` head (null = [`DEFAULT_ACTION_COMPONENTS`]); read by no
    /// other head.
    #[serde(default)]
    pub action_components: Option<usize>,
    /// How the `mixture` head acts (null = `sample`); read by no other head.
    #[serde(default)]
    pub mixture_act: Option<MixtureAct>,
    #[serde(default = "d_timestep")]
    pub timestep_embedding: TimestepEmbedding,
    /// Rows of the learned timestep table (DT's `max_ep_len`); later steps use the last row.
    #[serde(default = "d_max_t")]
    pub max_timestep: usize,
    /// Host-side state normalisation: `none` (paper default, METHOD.md §7) or `mean_std`.
    #[serde(default = "d_no_normalization")]
    pub state_normalization: StateNormalization,
}

impl PcdtConfig {
    /// Parses and checks a config, filling every derived default.
    pub fn from_json(id: &str, config: &Value) -> Result<Self> {
        let mut c: Self = augur_nn::parse_config(id, config)?;
        c.policy_hidden = Some(c.policy_hidden.unwrap_or(c.hidden));
        c.ae_ff = Some(c.ae_ff.unwrap_or(4 * c.hidden));
        c.policy_ff = Some(c.policy_ff.unwrap_or(4 * c.policy_hidden()));
        c.policy_weight_decay = Some(c.policy_weight_decay.unwrap_or(match c.policy_optimizer {
            OptimKind::Adam => 0.0,
            OptimKind::AdamW => 1e-4,
        }));
        c.check().map_err(|e| Error::invalid(format!("{id} config: {e}")))?;
        if c.action_head == ActionHead::Mixture {
            c.action_components = Some(c.action_components.unwrap_or(DEFAULT_ACTION_COMPONENTS));
            c.mixture_act = Some(c.mixture_act.unwrap_or(MixtureAct::Sample));
        }
        Ok(c)
    }

    fn check(&self) -> std::result::Result<(), String> {
        for (name, v) in [
            ("observation_dim", self.observation_dim),
            ("action_dim", self.action_dim),
            ("goal_dim", self.goal_dim),
            ("k", self.k),
            ("hidden", self.hidden),
            ("max_timestep", self.max_timestep),
        ] {
            if v == 0 {
                return Err(format!("'{name}' must be positive"));
            }
        }
        if !self.hidden.is_multiple_of(self.ae_heads.max(1)) || self.ae_heads == 0 {
            return Err(format!("hidden {} is not divisible by ae_heads {}", self.hidden, self.ae_heads));
        }
        let ph = self.policy_hidden();
        if self.policy_heads == 0 || !ph.is_multiple_of(self.policy_heads) {
            return Err(format!("policy_hidden {ph} is not divisible by policy_heads {}", self.policy_heads));
        }
        if self.conditioning == Conditioning::Codes && !self.latent_projection && ph != self.hidden {
            return Err(format!(
                "z has width hidden = {} but the policy has {ph}: set latent_projection = true (the released code feeds z unprojected, METHOD.md §6.7)",
                self.hidden
            ));
        }
        for (name, p) in [("ae_dropout", self.ae_dropout), ("policy_dropout", self.policy_dropout)] {
            if !(0.0..1.0).contains(&p) {
                return Err(format!("'{name}' must be in [0, 1), got {p}"));
            }
        }
        if self.action_head == ActionHead::Mixture && self.action_components == Some(0) {
            return Err("'action_components' must be positive".into());
        }
        if self.action_head != ActionHead::Mixture {
            for (key, set) in
                [("action_components", self.action_components.is_some()), ("mixture_act", self.mixture_act.is_some())]
            {
                if set {
                    return Err(format!(
                        "'{key}' is read only by action_head \"mixture\" (this config's head is {})",
                        augur_plugin::serde_json::to_string(&self.action_head).unwrap_or_default()
                    ));
                }
            }
        }
        if let Some(dims) = &self.ae_loss_dims {
            if dims.is_empty() {
                return Err("'ae_loss_dims' must name at least one state dim (or be null for all)".into());
            }
            // Their range is checked against the data's states when training starts (the host
            // probes configs with unit dims).
            let mut seen = std::collections::HashSet::new();
            if let Some(d) = dims.iter().find(|d| !seen.insert(**d)) {
                return Err(format!("'ae_loss_dims' names dim {d} twice"));
            }
        }
        if let Some(d) = self.policy_ema.filter(|d| !(*d > 0.0 && *d < 1.0)) {
            return Err(format!("'policy_ema' must be in (0, 1) (or null for none), got {d}"));
        }
        Ok(())
    }

    pub fn policy_hidden(&self) -> usize {
        self.policy_hidden.unwrap_or(self.hidden)
    }

    pub fn encoder_tf(&self) -> augur_nn::TransformerConfig {
        augur_nn::TransformerConfig {
            hidden: self.hidden,
            heads: self.ae_heads,
            layers: self.encoder_layers,
            ff: self.ae_ff,
            dropout: self.ae_dropout,
            // Paper silent; released: pre-LN layers and a final LayerNorm (METHOD.md §6.1).
            norm: augur_nn::NormPlacement::Pre,
            final_norm: true,
            ln_eps: 1e-5,
            ..augur_nn::TransformerConfig::new(self.hidden, self.ae_heads, self.encoder_layers)
        }
    }

    pub fn decoder_tf(&self) -> augur_nn::TransformerConfig {
        augur_nn::TransformerConfig { layers: self.decoder_layers, ..self.encoder_tf() }
    }

    pub fn policy_tf(&self) -> augur_nn::TransformerConfig {
        augur_nn::TransformerConfig {
            hidden: self.policy_hidden(),
            heads: self.policy_heads,
            layers: self.policy_layers,
            ff: self.policy_ff,
            dropout: self.policy_dropout,
            norm: self.policy_norm,
            final_norm: self.policy_final_norm,
            ln_eps: 1e-5,
            ..augur_nn::TransformerConfig::new(self.policy_hidden(), self.policy_heads, self.policy_layers)
        }
    }

    pub fn ae_optim(&self) -> OptimConfig {
        OptimConfig { kind: OptimKind::Adam, lr: self.ae_lr, grad_clip: self.ae_grad_clip, ..Default::default() }
    }

    pub fn policy_optim(&self) -> OptimConfig {
        OptimConfig {
            kind: self.policy_optimizer,
            lr: self.policy_lr,
            weight_decay: self.policy_weight_decay.unwrap_or(0.0),
            grad_clip: self.policy_grad_clip,
            ema: self.policy_ema,
            ..Default::default()
        }
    }

    /// The mixture head's component count (1 for the single-output heads).
    pub fn action_components(&self) -> usize {
        match self.action_head {
            ActionHead::Mixture => self.action_components.unwrap_or(DEFAULT_ACTION_COMPONENTS),
            ActionHead::TanhMse | ActionHead::GaussianNll => 1,
        }
    }

    /// Outputs of the policy's head: the action, or per component a mean, a log-std and a
    /// weight logit.
    pub fn head_outputs(&self) -> usize {
        match self.action_head {
            ActionHead::Mixture => augur_nn::mixture::outputs(self.action_components(), self.action_dim),
            ActionHead::TanhMse | ActionHead::GaussianNll => self.action_dim,
        }
    }

    /// Tokens per timestep in the policy sequence: (z, s, a) or (z, s).
    pub fn tokens_per_step(&self) -> usize {
        if self.action_tokens { 3 } else { 2 }
    }
}
