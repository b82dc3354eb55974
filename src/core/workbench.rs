//! The workbench's state that keys and scripts act on: the dataset, mask and goal sampler a key
//! press trains with (a script sets them with `show(...)`), the model on show, and the job
//! board. [`Workbench::start_training`] is what the `t` key does: a job on the same training
//! path as a script's `train`, with a run directory.

use super::command::{GoalChoice, MaskChoice, ShownModel};
use super::data_paths;
use super::jobs::{EvalPlan, Job, JobBoard, LogFn, Plan, Severity, Sinks};
use super::presets::{collect_demos, create_model, model_config};
use crate::checkpoint::CheckpointHeader;
use crate::data::Dataset;
use crate::data::mask::{MaskGenerator, RandomRatio};
use crate::data::sampler::SamplerConfig;
use crate::plugin_host::{EnvFactory, EnvInstance, ModelFactory};
use crate::rollout::{EvalOptions, eval_projection, train_projection};
use crate::runs::train::PhasePlan;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::Arc;

/// Evaluation episodes during and after a workbench job, stepped over this many envs at once.
pub const EVAL_EPISODES: usize = 10;
const EVAL_ENVS: usize = 5;
/// Seeds of evaluation episodes start here, away from the demo-collection seeds (1000...).
const EVAL_SEED: u64 = 50_000;
/// The mask when none is scripted: PCDT's paper default, 30% of the valid history states hidden.
pub const DEFAULT_MASK_RATIO: f64 = 0.3;

/// Steps of the last phase between evaluations: a quarter of it for phases of 100 steps or more
/// (shorter jobs are evaluated at the end only).
pub fn eval_every(steps_per_phase: u64) -> u64 {
    if steps_per_phase >= 100 { steps_per_phase / 4 } else { steps_per_phase.max(1) }
}

/// A dataset put on the workbench (`show(ds)`).
#[derive(Clone)]
pub struct ChosenDataset {
    pub label: String,
    pub path: PathBuf,
    pub data: Arc<Dataset>,
}

pub struct Workbench {
    pub board: Arc<JobBoard>,
    pub runs_root: PathBuf,
    pub dataset: Option<ChosenDataset>,
    pub mask: Option<MaskChoice>,
    pub goal: Option<GoalChoice>,
    /// The scripted model on the panes (without its weights), if any.
    pub shown: Option<ShownModel>,
    pub batch_size: usize,
    /// Demo episodes collected when an env ships no dataset.
    pub demo_episodes: u64,
}

/// What `t` trains.
pub struct TrainRequest {
    pub env: EnvFactory,
    pub model: ModelFactory,
    /// The model config (the shown model's); `None`: the workbench preset for the env.
    pub config: Option<Value>,
    pub steps_per_phase: u64,
}

impl Workbench {
    pub fn new(board: Arc<JobBoard>, runs_root: PathBuf) -> Self {
        Self { board, runs_root, dataset: None, mask: None, goal: None, shown: None, batch_size: 32, demo_episodes: 40 }
    }

    /// Starts a training job for a key press: the workbench's dataset, else the shipped one
    /// for the env, else (said in the log) demonstrations collected now; the workbench's mask
    /// and goal sampler. Loading and model creation happen on the job's thread.
    pub fn start_training(&self, req: TrainRequest, log: LogFn) -> Arc<Job> {
        let name = format!("{}@{}", req.model.id, req.env.id);
        let dataset = self.dataset.clone();
        let mask = self.mask.clone();
        let goal = self.goal.clone();
        let runs_root = self.runs_root.clone();
        let (batch, demos) = (self.batch_size, self.demo_episodes);
        let say = log.clone();
        let prepare = Box::new(move |job: &Job| -> Result<Plan, String> {
            let TrainRequest { env, model, config, steps_per_phase } = req;
            let probe = EnvInstance::create(&env, &json!({})).map_err(|e| e.to_string())?;
            let spec = probe.spec().clone();
            let fits = |d: &Dataset| d.observation_dim == spec.observation.dim && d.action_dim == spec.action.dim;
            let (data, label, path) = match dataset {
                Some(d) if fits(&d.data) => (d.data, d.label, Some(d.path)),
                other => {
                    if let Some(d) = other {
                        say(
                            Severity::Warn,
                            &format!("dataset {} does not fit {} (its dims differ); not used", d.label, spec.id),
                        );
                    }
                    match data_paths::for_env(&data_paths::search_dirs(), &spec.id) {
                        Some(p) => {
                            let ds = crate::data::load(&p, &crate::data::LoadOptions::for_env(&spec.id))
                                .map_err(|e| format!("{}: {e}", p.display()))?;
                            let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned());
                            (Arc::new(ds), stem.unwrap_or_else(|| p.display().to_string()), Some(p))
                        }
                        None => {
                            say(
                                Severity::Info,
                                &format!(
                                    "{} ships no dataset: training on {demos} demonstration episodes collected now (show(dataset(...)) picks one)",
                                    spec.id
                                ),
                            );
                            let ds = collect_demos(&env, demos, 1000)?;
                            (Arc::new(ds), format!("demo:{demos}x{}", spec.id), None)
                        }
                    }
                }
            };
            say(
                Severity::Info,
                &format!(
                    "training {} on {label} ({} transitions, {} episodes)",
                    model.id,
                    data.len(),
                    data.episodes.len()
                ),
            );
            let mut cfg = config.unwrap_or_else(|| model_config(&model, &spec));
            cfg["observation_dim"] = json!(spec.observation.dim);
            cfg["action_dim"] = json!(spec.action.dim);
            let od = spec.observation.dim;
            let projection = train_projection(Some(&spec), od);
            if cfg.get("goal_dim").is_none() {
                cfg["goal_dim"] = json!(projection.dim(od));
            }
            let instance = create_model(&model, &spec, &cfg)?;
            let desc = instance.description().clone();
            let gd =
                desc.config.get("goal_dim").and_then(Value::as_u64).map(|g| g as usize).unwrap_or(projection.dim(od));
            if gd != projection.dim(od) {
                return Err(format!(
                    "model {} has goal_dim {gd}; {} data gives {}-dim goals ({projection:?})",
                    model.id,
                    spec.id,
                    projection.dim(od)
                ));
            }
            let mut sampler = SamplerConfig { batch_size: batch, seed: 9, ..Default::default() };
            if let Some(GoalChoice::Builtin { strategy, .. }) = &goal {
                sampler.goal = strategy.clone();
            }
            sampler.apply_model(&desc);
            sampler.batch_size = batch;
            sampler.projection = projection;
            let reads_keep = desc.phases_read(augur_plugin::fields::KEEP);
            if let Some(m) = &mask
                && let Some(k) = m.k
                && reads_keep
                && k != sampler.k
            {
                return Err(format!(
                    "the workbench mask {} was sampled for k = {k}, the model has k = {}; show it again after show(m)",
                    m.label, sampler.k
                ));
            }
            let mut masks: Vec<Box<dyn MaskGenerator>> = Vec::new();
            for i in 0..desc.phases.len() {
                masks.push(match &mask {
                    Some(m) => (m.build)(sampler.k, 100 + i as u64)?,
                    None => Box::new(RandomRatio { ratio: DEFAULT_MASK_RATIO }),
                });
            }
            let mask_label = match (&mask, reads_keep) {
                (_, false) => "none".to_string(),
                (Some(m), true) => m.label.clone(),
                (None, true) => format!("mask_random({DEFAULT_MASK_RATIO})"),
            };
            let goal_label = goal.as_ref().map(|g| g.label().to_string()).unwrap_or_else(|| sampler.goal.script_name());
            let goal_fn = match &goal {
                Some(GoalChoice::Script { build, .. }) => Some(build(data.clone(), job.cancel.clone())),
                _ => None,
            };
            let template = (!data.is_empty()).then(|| data.observation(0).to_vec());
            let eval_goal = eval_projection(&spec, gd, template.as_deref())?;
            let envs = (0..EVAL_ENVS)
                .map(|_| EnvInstance::create(&env, &json!({})).map_err(|e| e.to_string()))
                .collect::<Result<Vec<_>, _>>()?;
            let opts = EvalOptions { episodes: EVAL_EPISODES, seed: EVAL_SEED, goal: eval_goal, ..Default::default() };
            let mut header = CheckpointHeader::for_model(&desc, &model.version, &spec.id);
            header.plugin_id = model.id.clone();
            header.goal_dim = gd;
            header.goal_template = template.clone();
            header.mask = reads_keep.then(|| mask_label.clone());
            header.dataset_hash = path.as_deref().and_then(|p| crate::runs::file_hash(p).ok());
            let phases: Vec<PhasePlan> =
                desc.phases.iter().map(|p| PhasePlan::steps(p.name.clone(), steps_per_phase)).collect();
            let run_json = json!({
                "kind": "train",
                "started_by": "workbench key",
                "augur_version": env!("CARGO_PKG_VERSION"),
                "model": { "plugin_id": model.id, "plugin_version": model.version, "config": desc.config },
                "env_id": spec.id,
                "dataset": { "path": path.as_ref().map(|p| p.display().to_string()).unwrap_or(label.clone()), "hash": header.dataset_hash, "transitions": data.len(), "episodes": data.episodes.len() },
                "phases": phases.iter().map(|p| p.phase.clone()).collect::<Vec<_>>(),
                "steps_per_phase": steps_per_phase,
                "batch": batch,
                "sampler_seed": sampler.seed,
                "k": sampler.k,
                "L": sampler.future_len,
                "mask": mask_label,
                "goal_sampler": goal_label,
                "goal_projection": format!("{:?}", sampler.projection),
                "eval_every": eval_every(steps_per_phase),
            });
            Ok(Plan {
                model: instance,
                data,
                dataset_label: label,
                phases,
                sampler,
                masks,
                mask_label,
                goal_label,
                goal_fn,
                checkpoint_every: (steps_per_phase / 10).max(1),
                start_step: 0,
                header,
                eval: Some(EvalPlan { every: eval_every(steps_per_phase), envs, opts }),
                runs_root,
                run_name: format!("tui-{}", model.id),
                script: None,
                run_json,
            })
        });
        let sinks = Sinks { progress: None, log: Some(log), weights_every: 25 };
        // uid 0: the workbench's own model on the Rollout pane follows this job.
        self.board.spawn(&name, 0, prepare, sinks)
    }
}
