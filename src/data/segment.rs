//! Episode segmentation of flat D4RL arrays.
//!
//! D4RL's `sequence_dataset` splits on `terminals | timeouts`. On AntMaze `terminals` are not
//! episode ends (they mark proximity to the evaluation goal and come in clusters), so the AntMaze
//! preset splits on `timeouts` plus observation jumps (the robust rule of IQL/HIQL: an episode
//! ends where the next row does not continue the current one).

use std::ops::Range;

/// Where a jump between consecutive rows ends an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct JumpRule {
    /// An episode ends after row i when the distance exceeds this.
    pub threshold: f32,
    /// Observation dims compared (empty = all). With `next_observations` in the file the distance
    /// is ‖obs[i+1] − next_obs[i]‖ over these dims, otherwise ‖obs[i+1] − obs[i]‖.
    pub dims: Vec<usize>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SegmentOptions {
    pub timeouts: bool,
    pub terminals: bool,
    pub jump: Option<JumpRule>,
}

impl Default for SegmentOptions {
    /// D4RL's `sequence_dataset`: split on `terminals | timeouts`.
    fn default() -> Self {
        Self { timeouts: true, terminals: true, jump: None }
    }
}

impl SegmentOptions {
    /// AntMaze: timeouts, plus jumps of the agent's xy by more than 1 m in one step (resets);
    /// terminals are ignored.
    pub fn antmaze() -> Self {
        Self { timeouts: true, terminals: false, jump: Some(JumpRule { threshold: 1.0, dims: vec![0, 1] }) }
    }

    /// The preset for an env id (`antmaze*` → [`Self::antmaze`], otherwise the D4RL default).
    pub fn for_env(env_id: &str) -> Self {
        if env_id.to_ascii_lowercase().contains("antmaze") { Self::antmaze() } else { Self::default() }
    }
}

/// Splits rows `0..n` into episodes. Every row belongs to exactly one episode; a trailing run
/// after the last boundary is an episode too.
pub fn segment(
    obs: &[f32],
    obs_dim: usize,
    terminals: &[u8],
    timeouts: &[u8],
    next_obs: Option<&[f32]>,
    opts: &SegmentOptions,
) -> Vec<Range<usize>> {
    let n = obs.len().checked_div(obs_dim).unwrap_or(0);
    let mut out = Vec::new();
    let mut start = 0;
    let all: Vec<usize>;
    let dims: &[usize] = match &opts.jump {
        Some(j) if !j.dims.is_empty() => &j.dims,
        _ => {
            all = (0..obs_dim).collect();
            &all
        }
    };
    for i in 0..n {
        let mut end = (opts.timeouts && timeouts.get(i).copied().unwrap_or(0) != 0)
            || (opts.terminals && terminals.get(i).copied().unwrap_or(0) != 0);
        if !end
            && i + 1 < n
            && let Some(j) = &opts.jump
        {
            let a = match next_obs {
                Some(no) => &no[i * obs_dim..(i + 1) * obs_dim],
                None => &obs[i * obs_dim..(i + 1) * obs_dim],
            };
            let b = &obs[(i + 1) * obs_dim..(i + 2) * obs_dim];
            let d2: f32 = dims.iter().filter(|&&d| d < obs_dim).map(|&d| (b[d] - a[d]) * (b[d] - a[d])).sum();
            end = d2.sqrt() > j.threshold;
        }
        if end || i + 1 == n {
            out.push(start..i + 1);
            start = i + 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trailing_run_is_an_episode() {
        let obs = vec![0.0; 5];
        let eps = segment(&obs, 1, &[0; 5], &[0, 1, 0, 0, 0], None, &SegmentOptions::default());
        assert_eq!(eps, vec![0..2, 2..5]);
    }
}
