//! The batch contract between the host's trajectory sampler and model plugins.
//!
//! A model's `describe` lists, per training phase and for `act`/`predict`, the fields it needs
//! by these names, with shapes in the symbols below. The host resolves the symbols from the
//! model's resolved config (`ModelDescription::config`) and fills every listed field; a model
//! never has to know how windows, goals or masks were sampled (so rhai-scripted masking and goal
//! sampling apply to every model).
//!
//! Shape symbols: `B` batch (number of contexts for `act`/`predict`), `k` history length,
//! `L` future length, `K` lookahead (e.g. WT's waypoint horizon), `observation_dim`,
//! `action_dim`, `goal_dim`.
//!
//! Time runs oldest → newest along the `k` axis; the last position is the current step t.
//! Positions before an episode's start are padding: zeros in the data, 0 in `valid`.

/// `[B, k, observation_dim]` f32: states s_{t-k+1..t}.
pub const STATES: &str = "states";
/// `[B, k]` bool: 1 where the history position holds a real state (not padding).
pub const VALID: &str = "valid";
/// `[B, k]` bool: 1 where the state is shown to the model after the mask pattern; a subset of
/// `valid`. At inference `keep == valid`. PCDT drops (or zeroes) the others in its encoder.
pub const KEEP: &str = "keep";
/// `[B, k, action_dim]` f32: actions a_{t-k+1..t}. In `act` contexts the last one (a_t, the
/// action being chosen) is zero.
pub const ACTIONS: &str = "actions";
/// `[B, goal_dim]` f32: the goal the window is conditioned on (already projected per env).
pub const GOALS: &str = "goals";
/// `[B, L, observation_dim]` f32: states s_{t+1..t+L} (targets of PCDT's future prediction).
pub const FUTURE_STATES: &str = "future_states";
/// `[B, L]` bool: 1 where `future_states` holds a real state (0 past the episode's end).
pub const FUTURE_VALID: &str = "future_valid";
/// `[B, k, observation_dim]` f32: for each history position i, the state K steps after it
/// (clipped at the episode's end).
pub const LOOKAHEAD_STATES: &str = "lookahead_states";
/// `[B, k]` f32: returns-to-go R̂ at each history position (for DT_R).
pub const RETURNS_TO_GO: &str = "returns_to_go";
/// `[B, k]` i64: the episode time index of each history position (0 for padding).
pub const TIMESTEPS: &str = "timesteps";

/// Every field name the host knows how to fill.
pub const ALL: &[&str] =
    &[STATES, VALID, KEEP, ACTIONS, GOALS, FUTURE_STATES, FUTURE_VALID, LOOKAHEAD_STATES, RETURNS_TO_GO, TIMESTEPS];

/// Names of `predict` outputs the TUI knows how to draw.
pub mod predictions {
    /// `[B, L, observation_dim]` f32: predicted future states (PCDT's decoder), drawn as the
    /// predicted path through the env's `position_indices`.
    pub const FUTURE_STATES: &str = "future_states";
    /// `[B, k, observation_dim]` f32: reconstructed history states.
    pub const RECONSTRUCTION: &str = "reconstruction";
    /// `[B, k, hidden]` f32: latent codes (PCDT's z).
    pub const LATENTS: &str = "latents";
    /// `[B, action_dim]` f32: the action the model would take, the same values `act` returns
    /// for this context (the workbench steps with it instead of calling `act` again).
    pub const ACTION: &str = "action";
    /// `[B, goal_dim]` f32: a predicted waypoint (WT).
    pub const WAYPOINT: &str = "waypoint";
}

/// Model config keys the host always passes at creation.
pub mod config {
    pub const OBSERVATION_DIM: &str = "observation_dim";
    pub const ACTION_DIM: &str = "action_dim";
    pub const GOAL_DIM: &str = "goal_dim";
    /// Env spec JSON (optional, for models that want bounds or position indices).
    pub const ENV_SPEC: &str = "env_spec";
    /// `"cpu"` (default) or `"cuda"`.
    pub const DEVICE: &str = "device";
    pub const SEED: &str = "seed";
}
