//! The one training loop (scripts, REPL jobs and the TUI's `t` all run it, through
//! [`crate::core::jobs`]): phases in order, metrics to the run
//! directory, `last`/`best` checkpoints, a NaN/inf guard, cancellation, and resume (the step
//! count continues from the model's; the optimiser state travels in the plugin's save stream).
//!
//! State normalisation: for a model whose config says `state_normalization: "mean_std"` the
//! statistics are, in order, the sampler config's, the header template's (a resumed model keeps
//! the statistics it was trained with), or computed from the dataset; they go into every batch
//! and every checkpoint header, and come back in [`TrainOutcome::normalization`].

use super::RunDir;
use super::progress::Progress;
use crate::checkpoint::{self, CheckpointHeader};
use crate::data::Dataset;
use crate::data::mask::MaskGenerator;
use crate::data::normalize::{Normalization, StateNormalization};
use crate::data::sampler::{GoalIndexFn, Sampler, SamplerConfig};
use crate::plugin_host::ModelInstance;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// One phase to train for `steps` optimiser steps, or until `budget` of wall time has passed
/// (whichever comes first): methods compared at the same wall-clock budget each get what they
/// can do in it.
#[derive(Clone, Debug)]
pub struct PhasePlan {
    pub phase: String,
    pub steps: u64,
    pub budget: Option<Duration>,
}

impl PhasePlan {
    pub fn steps(phase: impl Into<String>, steps: u64) -> Self {
        Self { phase: phase.into(), steps, budget: None }
    }

    /// The steps this phase is expected to reach after `done` steps in `elapsed`: `steps`, or
    /// fewer when the budget runs out first at the rate so far (what progress bars show).
    pub fn projected_steps(&self, done: u64, elapsed: Duration) -> u64 {
        let rate = (done > 0).then(|| done as f64 / elapsed.as_secs_f64().max(1e-9));
        self.expected_steps(rate).max(done)
    }

    /// The steps this phase takes at `rate` steps/s (`steps` when it has no budget or the
    /// rate is unknown): what a board shows for a phase that has not started.
    pub fn expected_steps(&self, rate: Option<f64>) -> u64 {
        match (self.budget, rate) {
            (Some(b), Some(r)) => ((r * b.as_secs_f64()).ceil() as u64).min(self.steps),
            _ => self.steps,
        }
    }
}

/// An evaluation: the score (higher is better) and metrics to log.
pub type EvalFn<'a> = dyn FnMut(&mut ModelInstance) -> Result<(f64, Vec<(String, f64)>), String> + 'a;

/// Evaluation during training: called every `every` steps of the last phase (and at its end).
pub struct EvalHook<'a> {
    pub every: u64,
    pub run: &'a mut EvalFn<'a>,
}

pub struct TrainSpec<'a> {
    pub phases: Vec<PhasePlan>,
    pub sampler: SamplerConfig,
    /// A fresh mask generator per phase.
    pub mask: &'a mut dyn FnMut() -> Box<dyn MaskGenerator>,
    /// Steps between checkpoints (and best-by-loss checks).
    pub checkpoint_every: u64,
    /// The model's step count before this run (resume).
    pub start_step: u64,
    /// Header template; `training_step` and `phase` are filled per checkpoint.
    pub header: CheckpointHeader,
    /// Sample on a background thread (off when the mask generator must stay on this thread).
    pub prefetch: bool,
    pub eval: Option<EvalHook<'a>>,
    /// Goal indices chosen on this thread (a rhai goal function) instead of
    /// `sampler.goal`; sampling then runs inline (no prefetch thread).
    pub goal_fn: Option<&'a mut dyn GoalIndexFn>,
    /// Told of every step and evaluation (the workbench's job board).
    pub observer: Option<&'a mut dyn TrainObserver>,
}

/// Who watches a run step by step. Every method runs on the training thread, between steps.
pub trait TrainObserver {
    /// After each optimiser step, with that step's metrics; may block (a paused job) or save
    /// the weights (a live view of the model).
    fn step(
        &mut self,
        _model: &mut ModelInstance,
        _phase_index: usize,
        _phase: &str,
        _step: u64,
        _metrics: &[(String, f64)],
    ) {
    }
    /// An evaluation starts (`true`) or ends.
    fn evaluating(&mut self, _on: bool) {}
    /// An evaluation's score and metrics at `step`.
    fn evaluated(&mut self, _step: u64, _score: f64, _metrics: &[(String, f64)]) {}
}

#[derive(Clone, Debug, PartialEq)]
pub enum TrainStatus {
    Completed,
    Cancelled,
    /// A non-finite metric at `step`.
    Diverged {
        step: u64,
        phase: String,
        metric: String,
        value: f64,
    },
}

#[derive(Clone, Debug)]
pub struct TrainOutcome {
    pub status: TrainStatus,
    /// The model's step count now (the last *good* step after a divergence).
    pub step: u64,
    /// Mean metrics of the last logged interval, per phase (`phase/name`).
    pub final_metrics: Vec<(String, f64)>,
    /// (step, value, criterion) of `best.augur`.
    pub best: Option<(u64, f64, String)>,
    /// Step stored in `last.augur`.
    pub last_checkpoint: Option<u64>,
    pub wall_s: f64,
    /// The statistics the batches were normalised with (`None` for raw-state models).
    pub normalization: Option<Arc<Normalization>>,
}

impl TrainStatus {
    pub fn name(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Cancelled => "cancelled",
            Self::Diverged { .. } => "diverged",
        }
    }
}

fn is_loss(name: &str) -> bool {
    name.contains("loss")
}

/// Runs the phases. Checkpoints go to `run.checkpoint("last")` / `("best")`; after a
/// divergence nothing more is written, so `last.augur` keeps the last good state.
pub fn train(
    model: &mut ModelInstance,
    ds: Arc<Dataset>,
    spec: TrainSpec<'_>,
    run: &mut RunDir,
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<TrainOutcome, String> {
    let started = Instant::now();
    let desc = model.description().clone();
    let run_path = run.path.clone();
    let io = move |e: std::io::Error| format!("{}: {e}", run_path.display());
    let mut step = spec.start_step;
    let mut best: Option<(u64, f64, String)> = None;
    let mut last_checkpoint = None;
    let mut final_metrics: Vec<(String, f64)> = Vec::new();
    let mut recent_scores: Vec<f64> = Vec::with_capacity(5);
    let every = spec.checkpoint_every.max(1);
    let n_phases = spec.phases.len();
    let TrainSpec { phases, mut sampler, mask, mut header, prefetch, mut eval, mut goal_fn, mut observer, .. } = spec;
    let prefetch = prefetch && goal_fn.is_none();
    let normalization = match StateNormalization::from_config(&desc.id, &desc.config)? {
        StateNormalization::None => {
            if sampler.normalization.is_some() || header.normalization.is_some() {
                return Err(format!(
                    "model '{}' has state_normalization = \"none\" but normalisation statistics were given",
                    desc.id
                ));
            }
            None
        }
        StateNormalization::MeanStd => {
            let n = match (sampler.normalization.take(), header.normalization.take()) {
                (Some(n), _) => n,
                (None, Some(h)) => Arc::new(h),
                (None, None) => Arc::new(Normalization::from_dataset(&ds, &sampler.projection)?),
            };
            header.normalization = Some((*n).clone());
            sampler.normalization = Some(n.clone());
            Some(n)
        }
    };

    let save = |model: &mut ModelInstance, which: &str, step: u64, phase: &str, run: &RunDir| -> Result<(), String> {
        let mut h = header.clone();
        h.training_step = step;
        h.phase = Some(phase.to_string());
        let bytes = model.save().map_err(|e| e.to_string())?;
        checkpoint::write(&run.checkpoint(which), &bytes, &h).map_err(|e| e.to_string())
    };

    for (pi, plan) in phases.iter().enumerate() {
        let last_phase = pi + 1 == n_phases;
        let phase = plan.phase.as_str();
        let s = Sampler::for_model(ds.clone(), sampler.clone(), &desc, phase, mask()).map_err(|e| e.to_string())?;
        enum Source {
            Inline(Box<Sampler>),
            Background(crate::data::sampler::Prefetcher),
        }
        let mut source = if prefetch { Source::Background(s.prefetch(2)) } else { Source::Inline(Box::new(s)) };
        let label = format!("train {}/{phase}", desc.id);
        let phase_start = Instant::now();
        let mut sums: Vec<(String, f64, u32)> = Vec::new();
        let mut phase_best: Option<f64> = None;
        let mut shown: Vec<(String, f64)> = Vec::new();
        for i in 0..plan.steps {
            if cancel.load(Ordering::Relaxed) {
                save(model, "last", step, phase, run)?;
                run.flush().map_err(&io)?;
                return Ok(TrainOutcome {
                    status: TrainStatus::Cancelled,
                    step,
                    final_metrics,
                    best,
                    last_checkpoint: Some(step),
                    wall_s: started.elapsed().as_secs_f64(),
                    normalization: normalization.clone(),
                });
            }
            let batch = match &mut source {
                Source::Inline(s) => match goal_fn.as_deref_mut() {
                    Some(f) => s.next_batch_with_goals(f).map_err(|e| format!("step {} ({phase}): {e}", step + 1))?,
                    None => s.next_batch(),
                },
                Source::Background(p) => p.next_batch().ok_or("the sampler thread stopped")?,
            };
            let metrics = match model.train_step(phase, &batch) {
                Ok(m) => m,
                // A plugin that refuses a non-finite loss says so with its own status (ABI 1.1).
                Err(e) if e.status == augur_plugin::abi::AugurStatus::DIVERGED => {
                    run.flush().map_err(&io)?;
                    // The value only shows in the message; the status is what decides.
                    let value = if e.message.contains("inf") { f64::INFINITY } else { f64::NAN };
                    return Ok(TrainOutcome {
                        status: TrainStatus::Diverged {
                            step: step + 1,
                            phase: phase.into(),
                            metric: "loss".into(),
                            value,
                        },
                        step,
                        final_metrics,
                        best,
                        last_checkpoint,
                        wall_s: started.elapsed().as_secs_f64(),
                        normalization: normalization.clone(),
                    });
                }
                Err(e) => return Err(format!("step {}: {e}", step + 1)),
            };
            let any_loss = metrics.iter().any(|(n, _)| is_loss(n));
            if let Some((name, value)) = metrics.iter().find(|(n, v)| (!any_loss || is_loss(n)) && !v.is_finite()) {
                run.flush().map_err(&io)?;
                return Ok(TrainOutcome {
                    status: TrainStatus::Diverged {
                        step: step + 1,
                        phase: phase.into(),
                        metric: name.clone(),
                        value: *value,
                    },
                    step,
                    final_metrics,
                    best,
                    last_checkpoint,
                    wall_s: started.elapsed().as_secs_f64(),
                    normalization: normalization.clone(),
                });
            }
            step += 1;
            if let Some(o) = observer.as_deref_mut() {
                o.step(model, pi, phase, step, &metrics);
            }
            for (name, v) in &metrics {
                run.scalar(step, &format!("{phase}/{name}"), *v).map_err(&io)?;
                match sums.iter_mut().find(|(n, _, _)| n == name) {
                    Some(e) => {
                        e.1 += v;
                        e.2 += 1;
                    }
                    None => sums.push((name.clone(), *v, 1)),
                }
            }
            let done = i + 1;
            let out_of_time = plan.budget.is_some_and(|b| phase_start.elapsed() >= b);
            let phase_end = done == plan.steps || out_of_time;
            let boundary = done % every == 0 || phase_end;
            if boundary {
                let means: Vec<(String, f64)> = sums.iter().map(|(n, s, c)| (n.clone(), s / *c as f64)).collect();
                sums.clear();
                save(model, "last", step, phase, run)?;
                last_checkpoint = Some(step);
                shown = means.iter().filter(|(n, _)| is_loss(n)).cloned().collect();
                if shown.is_empty() {
                    shown = means.clone();
                }
                for (n, v) in &means {
                    let key = format!("{phase}/{n}");
                    match final_metrics.iter_mut().find(|(k, _)| *k == key) {
                        Some(e) => e.1 = *v,
                        None => final_metrics.push((key, *v)),
                    }
                }
                // Best by loss (lower is better) unless evaluation runs during training.
                if eval.is_none()
                    && let Some((_, loss)) = shown.first()
                    && phase_best.is_none_or(|b| *loss < b)
                {
                    phase_best = Some(*loss);
                    save(model, "best", step, phase, run)?;
                    best = Some((step, *loss, format!("{phase}/{} (lowest interval mean)", shown[0].0)));
                }
                run.flush().map_err(&io)?;
            }
            if last_phase
                && let Some(hook) = eval.as_mut()
                && (done % hook.every.max(1) == 0 || phase_end)
            {
                if let Some(o) = observer.as_deref_mut() {
                    o.evaluating(true);
                }
                let evaluated = (hook.run)(model);
                if let Some(o) = observer.as_deref_mut() {
                    o.evaluating(false);
                }
                let (score, ms) = evaluated?;
                if let Some(o) = observer.as_deref_mut() {
                    o.evaluated(step, score, &ms);
                }
                for (n, v) in &ms {
                    run.scalar(step, &format!("eval/{n}"), *v).map_err(&io)?;
                }
                // The released PCDT code reports the best of the last 5 evaluations; the paper's
                // protocol (and `eval/score`) is the final checkpoint's. Both are logged.
                if recent_scores.len() == 5 {
                    recent_scores.remove(0);
                }
                recent_scores.push(score);
                let max_last5 = recent_scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                run.scalar(step, "eval/max_last5", max_last5).map_err(&io)?;
                for (key, v) in [("eval/score", score), ("eval/max_last5", max_last5)] {
                    match final_metrics.iter_mut().find(|(k, _)| k == key) {
                        Some(e) => e.1 = v,
                        None => final_metrics.push((key.to_string(), v)),
                    }
                }
                if best.as_ref().is_none_or(|b| score > b.1) {
                    save(model, "best", step, phase, run)?;
                    best = Some((step, score, "eval/score (highest)".into()));
                }
            }
            let elapsed = phase_start.elapsed();
            progress(&Progress {
                label: label.clone(),
                done,
                total: if phase_end { done } else { plan.projected_steps(done, elapsed) },
                elapsed,
                metrics: shown.clone(),
                finished: phase_end,
            });
            if phase_end {
                break;
            }
        }
        if plan.steps == 0 {
            continue;
        }
    }
    run.flush().map_err(&io)?;
    Ok(TrainOutcome {
        status: TrainStatus::Completed,
        step,
        final_metrics,
        best,
        last_checkpoint,
        wall_s: started.elapsed().as_secs_f64(),
        normalization,
    })
}

#[cfg(test)]
mod tests {
    use super::PhasePlan;
    use std::time::Duration;

    #[test]
    fn a_timed_phase_projects_its_steps_from_the_rate_so_far() {
        let timed = PhasePlan { phase: "policy".into(), steps: u64::MAX, budget: Some(Duration::from_secs(20)) };
        // 50 steps in 5 s: 10 steps/s for 20 s.
        assert_eq!(timed.projected_steps(50, Duration::from_secs(5)), 200);
        assert_eq!(timed.expected_steps(Some(10.0)), 200);
        // Unknown rate: only the bound.
        assert_eq!(timed.expected_steps(None), u64::MAX);
        // Steps cap the projection, and it never falls below what is done.
        let capped = PhasePlan { steps: 120, ..timed.clone() };
        assert_eq!(capped.projected_steps(50, Duration::from_secs(5)), 120);
        assert_eq!(timed.projected_steps(300, Duration::from_secs(30)), 300);
        assert_eq!(PhasePlan::steps("ae", 7).projected_steps(3, Duration::from_secs(1)), 7);
    }
}
