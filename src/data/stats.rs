//! Summary statistics of a dataset (what `augur dataset info` prints).

use super::{Dataset, Format, KeyInfo};
use serde::Serialize;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MinMeanMax {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

impl MinMeanMax {
    fn of(v: impl Iterator<Item = f64>) -> Option<Self> {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for x in v {
            min = min.min(x);
            max = max.max(x);
            sum += x;
            n += 1;
        }
        (n > 0).then(|| Self { min, mean: sum / n as f64, max })
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DatasetStats {
    pub file: String,
    pub format: Format,
    pub keys: Vec<KeyInfo>,
    /// Stored dtypes of the core arrays.
    pub dtypes: std::collections::BTreeMap<String, String>,
    pub transitions: usize,
    pub observation_dim: usize,
    pub action_dim: usize,
    pub episodes: usize,
    pub episode_length: Option<MinMeanMax>,
    pub episode_return: Option<MinMeanMax>,
    pub terminals: usize,
    pub timeouts: usize,
    /// Episodes counted as successful: any step with `infos/success` > 0 when the file has it,
    /// otherwise any positive reward.
    pub successful_episodes: usize,
    pub success_rate: f64,
    /// `infos/success` or `rewards > 0`.
    pub success_from: String,
    pub infos: Vec<String>,
}

impl DatasetStats {
    pub fn compute(ds: &Dataset) -> Self {
        let lens = MinMeanMax::of(ds.episodes.iter().map(|e| e.len() as f64));
        let rets = MinMeanMax::of(ds.episodes.iter().map(|e| ds.rewards[e.clone()].iter().sum::<f64>()));
        let success = ds.infos.get("success").filter(|a| a.row_len() == 1);
        let successful = ds
            .episodes
            .iter()
            .filter(|e| match success {
                Some(s) => (e.start..e.end).any(|i| s.data[i] > 0.0),
                None => (e.start..e.end).any(|i| ds.rewards[i] > 0.0),
            })
            .count();
        Self {
            file: ds.source.display().to_string(),
            format: ds.format,
            keys: ds.keys.clone(),
            dtypes: ds.stored_dtypes.clone(),
            transitions: ds.len(),
            observation_dim: ds.observation_dim,
            action_dim: ds.action_dim,
            episodes: ds.episodes.len(),
            episode_length: lens,
            episode_return: rets,
            terminals: ds.terminals.iter().filter(|&&t| t != 0).count(),
            timeouts: ds.timeouts.iter().filter(|&&t| t != 0).count(),
            successful_episodes: successful,
            success_rate: if ds.episodes.is_empty() { 0.0 } else { successful as f64 / ds.episodes.len() as f64 },
            success_from: if success.is_some() { "infos/success".into() } else { "rewards > 0".into() },
            infos: ds.infos.keys().cloned().collect(),
        }
    }
}
