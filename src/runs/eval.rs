//! Evaluation over several seeds: [`crate::rollout::evaluate`] once per seed, aggregated into
//! mean ± std over seeds (of score, success rate and final distance) for tables and plots.

use super::progress::Progress;
use crate::plugin_host::{EnvInstance, ModelInstance};
use crate::rollout::evaluate::{self as rollout, EpisodeResult, EvalOptions, mean_std};
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// One evaluation episode and the seed group it belongs to.
#[derive(Clone, Debug, Serialize)]
pub struct Episode {
    /// Index of the seed group in [`SeedsReport::per_seed`].
    pub seed_group: usize,
    #[serde(flatten)]
    pub result: EpisodeResult,
}

impl std::ops::Deref for Episode {
    type Target = EpisodeResult;
    fn deref(&self) -> &EpisodeResult {
        &self.result
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct SeedResult {
    pub seed: u64,
    pub mean_score: f64,
    pub success_rate: f64,
    pub mean_final_distance: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SeedsReport {
    pub env_id: String,
    pub per_seed: Vec<SeedResult>,
    /// Mean ± std over seeds of the per-seed mean score.
    pub mean_score: f64,
    pub std_score: f64,
    pub success_rate: f64,
    pub success_std: f64,
    pub final_distance: Option<f64>,
    pub final_distance_std: Option<f64>,
    pub episodes: Vec<Episode>,
    pub wall_s: f64,
}

/// Runs `base.episodes` episodes for each seed in `seeds` (episode e of seed s uses env seed
/// `s * 1_000_000 + e`) through [`rollout::evaluate_cancellable`], and aggregates per seed.
/// `progress` gets (done, total) episodes; `cancel` stops between steps.
pub fn evaluate_seeds(
    model: &mut ModelInstance,
    envs: &mut [EnvInstance],
    base: &EvalOptions,
    seeds: &[u64],
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<SeedsReport, String> {
    let started = Instant::now();
    let total = (base.episodes * seeds.len()) as u64;
    let label =
        format!("evaluate {} on {}", model.description().id, envs.first().map_or("?", |e| e.spec().id.as_str()));
    let mut episodes = Vec::new();
    let mut per_seed = Vec::new();
    let mut env_id = String::new();
    for (group, &seed) in seeds.iter().enumerate() {
        let opts = EvalOptions { seed: seed * 1_000_000, ..base.clone() };
        let offset = episodes.len() as u64;
        let report = rollout::evaluate_cancellable(
            model,
            envs,
            &opts,
            |done, _| {
                let done = offset + done as u64;
                progress(&Progress {
                    label: label.clone(),
                    done,
                    total,
                    elapsed: started.elapsed(),
                    metrics: vec![],
                    finished: done == total,
                });
                true
            },
            cancel,
        )?;
        env_id = report.env_id;
        let scores: Vec<f64> = report.episodes.iter().map(|r| r.score).collect();
        let dists: Vec<f64> = report.episodes.iter().filter_map(|r| r.final_distance).collect();
        per_seed.push(SeedResult {
            seed,
            mean_score: mean_std(&scores).0,
            success_rate: report.success_rate,
            mean_final_distance: (!dists.is_empty()).then(|| mean_std(&dists).0),
        });
        episodes.extend(report.episodes.into_iter().map(|e| Episode { seed_group: group, result: e }));
    }
    let (mean_score, std_score) = mean_std(&per_seed.iter().map(|s| s.mean_score).collect::<Vec<_>>());
    let (success_rate, success_std) = mean_std(&per_seed.iter().map(|s| s.success_rate).collect::<Vec<_>>());
    let d: Vec<f64> = per_seed.iter().filter_map(|s| s.mean_final_distance).collect();
    let (fd, fds) = if d.len() == per_seed.len() && !d.is_empty() {
        let (m, s) = mean_std(&d);
        (Some(m), Some(s))
    } else {
        (None, None)
    };
    Ok(SeedsReport {
        env_id,
        per_seed,
        mean_score,
        std_score,
        success_rate,
        success_std,
        final_distance: fd,
        final_distance_std: fds,
        episodes,
        wall_s: started.elapsed().as_secs_f64(),
    })
}
