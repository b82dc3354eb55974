//! The rolling context of the last k steps of N parallel episodes, turned into the `act` /
//! `predict` fields a model describes (plugins/sdk/src/fields.rs).
//!
//! Unfilled positions (fewer than k steps since reset) are left-padded with zeros and marked
//! invalid, so models mask them (plugins/models/pcdt/METHOD.md §3 "Inference"; §6.10 on warm-up).
//!
//! State normalisation ([`crate::data::normalize`]): the buffer keeps raw observations and
//! goals; with statistics attached ([`ContextBuffer::with_normalization`]) the `states` and
//! `goals` it hands the model are normalised exactly as the training sampler normalised them
//! (padding stays zero), and [`ContextBuffer::raw_predictions`] maps state-valued `predict`
//! outputs back to raw units. Every caller (evaluation, script rollouts, the TUI) gets the same
//! transform by going through the buffer.

use crate::data::normalize::Normalization;
use augur_plugin::fields::{self, predictions};
use augur_plugin::spec::{Dim, FieldSpec};
use augur_plugin::{Tensor, TensorData};
use std::sync::Arc;

/// Context of N episodes: per env a ring of the last k (state, action, return-to-go, t).
#[derive(Clone, Debug)]
pub struct ContextBuffer {
    n: usize,
    k: usize,
    obs_dim: usize,
    act_dim: usize,
    goal_dim: usize,
    /// [n][k] slots, oldest first after `roll`; `len[i]` are filled (at the right end).
    states: Vec<f32>,
    actions: Vec<f32>,
    rtg: Vec<f32>,
    timesteps: Vec<i64>,
    len: Vec<usize>,
    goals: Vec<f32>,
    t: Vec<i64>,
    return_left: Vec<f32>,
    norm: Option<Arc<Normalization>>,
}

impl ContextBuffer {
    pub fn new(n: usize, k: usize, obs_dim: usize, act_dim: usize, goal_dim: usize) -> Self {
        assert!(k > 0, "context length k must be positive");
        Self {
            n,
            k,
            obs_dim,
            act_dim,
            goal_dim,
            states: vec![0.0; n * k * obs_dim],
            actions: vec![0.0; n * k * act_dim],
            rtg: vec![0.0; n * k],
            timesteps: vec![0; n * k],
            len: vec![0; n],
            goals: vec![0.0; n * goal_dim],
            t: vec![0; n],
            return_left: vec![0.0; n],
            norm: None,
        }
    }

    /// Attaches the model's normalisation statistics (`None`: raw units); they must have this
    /// buffer's observation and goal dims.
    pub fn with_normalization(mut self, norm: Option<Arc<Normalization>>) -> Result<Self, String> {
        if let Some(n) = &norm {
            let mut n = (**n).clone();
            n.check(self.obs_dim, self.goal_dim).map_err(|e| format!("normalisation statistics: {e}"))?;
            self.norm = Some(Arc::new(n));
        } else {
            self.norm = None;
        }
        Ok(self)
    }

    /// The statistics `fields` normalises with.
    pub fn normalization(&self) -> Option<&Arc<Normalization>> {
        self.norm.as_ref()
    }

    /// Maps the state-valued outputs of `predict` back to raw units in place (a no-op without
    /// statistics): `future_states` and `reconstruction` (last dim = observation dim) with the
    /// state statistics, `waypoint` (last dim = goal dim) with the goal statistics. Other
    /// outputs (actions, latents) are left as they are.
    pub fn raw_predictions(&self, preds: &mut [(String, Tensor)]) {
        if let Some(n) = &self.norm {
            denormalize_predictions(n, preds);
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub fn k(&self) -> usize {
        self.k
    }

    /// Starts episode `i` from its first observation, goal and target return (DT_R).
    pub fn reset(&mut self, i: usize, obs: &[f32], goal: &[f32], target_return: f32) {
        let (k, od, ad) = (self.k, self.obs_dim, self.act_dim);
        self.states[i * k * od..(i + 1) * k * od].fill(0.0);
        self.actions[i * k * ad..(i + 1) * k * ad].fill(0.0);
        self.rtg[i * k..(i + 1) * k].fill(0.0);
        self.timesteps[i * k..(i + 1) * k].fill(0);
        self.len[i] = 0;
        self.t[i] = 0;
        self.return_left[i] = target_return;
        self.set_goal(i, goal);
        self.push_state(i, obs);
    }

    pub fn set_goal(&mut self, i: usize, goal: &[f32]) {
        let gd = self.goal_dim;
        self.goals[i * gd..(i + 1) * gd].copy_from_slice(&goal[..gd]);
    }

    /// Shifts env i's window left by one and writes `obs` as the newest state.
    fn push_state(&mut self, i: usize, obs: &[f32]) {
        let (k, od, ad) = (self.k, self.obs_dim, self.act_dim);
        let s = &mut self.states[i * k * od..(i + 1) * k * od];
        s.copy_within(od.., 0);
        s[(k - 1) * od..].copy_from_slice(&obs[..od]);
        let a = &mut self.actions[i * k * ad..(i + 1) * k * ad];
        a.copy_within(ad.., 0);
        a[(k - 1) * ad..].fill(0.0);
        let r = &mut self.rtg[i * k..(i + 1) * k];
        r.copy_within(1.., 0);
        r[k - 1] = self.return_left[i];
        let ts = &mut self.timesteps[i * k..(i + 1) * k];
        ts.copy_within(1.., 0);
        ts[k - 1] = self.t[i];
        self.len[i] = (self.len[i] + 1).min(k);
    }

    /// Records env i's step: the action taken at the newest state, its reward, and the next
    /// observation (which becomes the newest state).
    pub fn record_step(&mut self, i: usize, action: &[f32], reward: f64, next_obs: &[f32]) {
        let (k, ad) = (self.k, self.act_dim);
        self.actions[(i * k + k - 1) * ad..(i * k + k) * ad].copy_from_slice(&action[..ad]);
        self.return_left[i] -= reward as f32;
        self.t[i] += 1;
        self.push_state(i, next_obs);
    }

    /// The newest state of env i.
    pub fn current_state(&self, i: usize) -> &[f32] {
        let (k, od) = (self.k, self.obs_dim);
        &self.states[(i * k + k - 1) * od..(i * k + k) * od]
    }

    fn valid(&self) -> Vec<u8> {
        let k = self.k;
        (0..self.n).flat_map(|i| (0..k).map(move |j| (j >= k - self.len[i]) as u8)).collect()
    }

    /// The states as the model sees them: normalised where the window is filled, zero padding.
    fn model_states(&self) -> Vec<f32> {
        let mut s = self.states.clone();
        if let Some(norm) = &self.norm {
            let (k, od) = (self.k, self.obs_dim);
            for i in 0..self.n {
                norm.normalize_states(&mut s[(i * k + k - self.len[i]) * od..(i + 1) * k * od]);
            }
        }
        s
    }

    fn model_goals(&self) -> Vec<f32> {
        let mut g = self.goals.clone();
        if let Some(norm) = &self.norm {
            norm.normalize_goals(&mut g);
        }
        g
    }

    /// Builds the fields `specs` asks for (by name, see fields.rs), for all N envs. Dims are
    /// checked against the specs; the error names the field.
    pub fn fields(&self, specs: &[FieldSpec]) -> Result<Vec<(String, Tensor)>, String> {
        let (n, k) = (self.n as i64, self.k as i64);
        specs
            .iter()
            .map(|spec| {
                let (shape, data) = match spec.name.as_str() {
                    fields::STATES => (vec![n, k, self.obs_dim as i64], TensorData::F32(self.model_states())),
                    fields::VALID | fields::KEEP => (vec![n, k], TensorData::Bool(self.valid())),
                    fields::ACTIONS => (vec![n, k, self.act_dim as i64], TensorData::F32(self.actions.clone())),
                    fields::GOALS => (vec![n, self.goal_dim as i64], TensorData::F32(self.model_goals())),
                    fields::RETURNS_TO_GO => (vec![n, k], TensorData::F32(self.rtg.clone())),
                    fields::TIMESTEPS => (vec![n, k], TensorData::I64(self.timesteps.clone())),
                    other => {
                        return Err(format!(
                            "the model asks for context field '{other}', which a rollout cannot provide"
                        ));
                    }
                };
                check_shape(spec, &shape)?;
                Ok((spec.name.clone(), Tensor { shape, data }))
            })
            .collect()
    }
}

/// [`ContextBuffer::raw_predictions`] for callers that hold the statistics themselves.
pub fn denormalize_predictions(norm: &Normalization, preds: &mut [(String, Tensor)]) {
    for (name, t) in preds.iter_mut() {
        let last = t.shape.last().copied().unwrap_or(0).max(0) as usize;
        let TensorData::F32(v) = &mut t.data else { continue };
        match name.as_str() {
            predictions::FUTURE_STATES | predictions::RECONSTRUCTION if last == norm.observation_dim() => {
                norm.denormalize_states(v)
            }
            predictions::WAYPOINT if last == norm.goal_dim() && last > 0 => norm.denormalize_goals(v),
            _ => {}
        }
    }
}

/// Checks fixed dims of `spec` against `shape` (symbols are trusted: the host resolved them).
fn check_shape(spec: &FieldSpec, shape: &[i64]) -> Result<(), String> {
    if spec.shape.len() != shape.len() {
        return Err(format!(
            "context field '{}': the model wants {} dims, the rollout has {:?}",
            spec.name,
            spec.shape.len(),
            shape
        ));
    }
    for (d, &got) in spec.shape.iter().zip(shape) {
        if let Dim::Fixed(want) = d
            && *want != got
        {
            return Err(format!(
                "context field '{}': the model wants shape {:?}, the rollout has {shape:?}",
                spec.name, spec.shape
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(name: &str, rank: usize) -> FieldSpec {
        FieldSpec::f32(name, &vec![Dim::Symbol("B".into()); rank], "")
    }

    #[test]
    fn the_window_rolls_left_pads_and_aligns_actions() {
        let mut c = ContextBuffer::new(2, 3, 1, 1, 1);
        c.reset(0, &[10.0], &[5.0], 1.0);
        c.reset(1, &[20.0], &[6.0], 1.0);
        c.record_step(0, &[0.5], 0.0, &[11.0]);
        let f = c.fields(&[spec("states", 3), spec("valid", 2), spec("actions", 3), spec("timesteps", 2)]).unwrap();
        assert_eq!(f[0].1.as_f32().unwrap(), &[0.0, 10.0, 11.0, 0.0, 0.0, 20.0]);
        assert_eq!(f[1].1.data, TensorData::Bool(vec![0, 1, 1, 0, 0, 1]));
        // a_t for the state it was taken in; the newest action is unknown (zero).
        assert_eq!(f[2].1.as_f32().unwrap(), &[0.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(f[3].1.data, TensorData::I64(vec![0, 0, 1, 0, 0, 0]));
        for s in 12..16 {
            c.record_step(0, &[1.0], 0.25, &[s as f32]);
        }
        assert_eq!(c.current_state(0), &[15.0]);
        let f = c.fields(&[spec("states", 3), spec("valid", 2), spec("returns_to_go", 2)]).unwrap();
        assert_eq!(&f[0].1.as_f32().unwrap()[..3], &[13.0, 14.0, 15.0]);
        assert_eq!(f[1].1.data, TensorData::Bool(vec![1, 1, 1, 0, 0, 1]));
        assert_eq!(&f[2].1.as_f32().unwrap()[..3], &[0.5, 0.25, 0.0]);
        assert!(c.fields(&[spec("future_states", 3)]).unwrap_err().contains("future_states"));
    }
}
