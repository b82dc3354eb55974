//! Background training jobs: every training, from the TUI's `t`, a REPL `start(...)` or a
//! script's `train(...)` (which is `start(...).wait()`), is one [`Job`] on the [`JobBoard`]. A job
//! runs the run-directory training loop ([`crate::runs::train`]: run.json, metrics.csv,
//! TensorBoard, last/best checkpoints, NaN stop, resume) on a thread of its own and publishes a
//! [`JobView`] (curves, rate, evaluation scores) and, every few steps, its weights, to whoever
//! watches. When it ends, the model instance and the outcome wait in the job until its owner
//! takes them back ([`Job::take_finished`]).
//!
//! A job gets everything it trains with as a [`Plan`], built by a [`Prepare`] closure on the job
//! thread (the TUI's jobs load their dataset and create their model there, so a key never waits
//! on disk or on a plugin) or prepared beforehand by the scripting API, whose values live on the
//! script thread.

use super::mailbox::Mailbox;
use crate::checkpoint::CheckpointHeader;
use crate::data::Dataset;
use crate::data::mask::{KeepAll, MaskGenerator};
use crate::data::normalize::{Normalization, StateNormalization};
use crate::data::sampler::{GoalIndexFn, SamplerConfig};
use crate::plugin_host::{EnvInstance, ModelInstance};
use crate::rollout::EvalOptions;
use crate::runs::RunDir;
use crate::runs::progress::Progress;
use crate::runs::train::{self, EvalHook, PhasePlan, TrainObserver, TrainOutcome, TrainSpec, TrainStatus};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Points kept per loss curve (older ones are thinned, see [`push_thinned`]).
pub const MAX_POINTS: usize = 1200;
/// Finished jobs kept on the board (the newest; running ones are always kept).
const KEEP_FINISHED: usize = 16;

/// What the Training pane shows of one job. Steps count from the job's start (a resumed
/// model's earlier steps are not part of this job).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobView {
    pub id: u64,
    /// e.g. `pcdt@sawyer-reach-v0`.
    pub run: String,
    pub phases: Vec<String>,
    pub curves: Vec<Vec<(f64, f64)>>,
    pub phase: usize,
    pub step: u64,
    pub total: u64,
    pub steps_per_sec: f64,
    pub eta_s: Option<f64>,
    pub lr: Option<f64>,
    pub last_loss: Option<f64>,
    /// The newest evaluation of this run, and its best one so far.
    pub last_eval: Option<EvalScore>,
    pub best_eval: Option<EvalScore>,
    /// An evaluation is running now (training waits for it).
    pub evaluating: bool,
    pub state: TrainState,
    pub dataset: String,
    /// The state mask pattern the sampler applies, e.g. "random 0.3"; "none" when no phase of
    /// the model reads a keep mask.
    pub mask: String,
    /// The goal sampler, e.g. `goal_uniform_future()` or `goal_fn(closure)`.
    pub goal: String,
    pub run_dir: Option<PathBuf>,
    /// Why it failed or stopped, when it did.
    pub message: Option<String>,
}

/// One evaluation of a training run: the mean normalised score (× 100, as `rollout::evaluate`
/// reports it) over `episodes` episodes, after `step` training steps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EvalScore {
    pub score: f64,
    pub success_rate: f64,
    pub episodes: usize,
    pub step: u64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TrainState {
    #[default]
    Idle,
    Preparing,
    Running,
    Paused,
    Done,
    Stopped,
    Failed,
}

impl TrainState {
    pub fn is_active(self) -> bool {
        matches!(self, TrainState::Preparing | TrainState::Running | TrainState::Paused)
    }
    pub fn name(self) -> &'static str {
        match self {
            TrainState::Idle => "idle",
            TrainState::Preparing => "preparing",
            TrainState::Running => "running",
            TrainState::Paused => "paused",
            TrainState::Done => "done",
            TrainState::Stopped => "stopped",
            TrainState::Failed => "failed",
        }
    }
}

/// Appends, halving the resolution (every other point) when the curve is full.
pub fn push_thinned(curve: &mut Vec<(f64, f64)>, p: (f64, f64)) {
    if curve.len() >= MAX_POINTS {
        let mut i = 0;
        curve.retain(|_| {
            i += 1;
            i % 2 == 1
        });
    }
    curve.push(p);
}

/// A model's weights as a job publishes them (plugin save stream + what acting with them needs).
#[derive(Clone)]
pub struct Weights {
    pub bytes: Vec<u8>,
    pub label: String,
    /// The state statistics the batches were normalised with (`mean_std` models).
    pub normalization: Option<Arc<Normalization>>,
    pub mask: Option<String>,
    /// The model's own step count.
    pub step: u64,
    /// A state of the training data, the template full-state goals are written into
    /// ([`crate::rollout::eval_projection`]).
    pub template: Option<Vec<f32>>,
}

/// Evaluation during training: `envs` stepped together, every `every` steps of the last phase.
pub struct EvalPlan {
    pub every: u64,
    pub envs: Vec<EnvInstance>,
    pub opts: EvalOptions,
}

/// Everything a job trains with.
pub struct Plan {
    pub model: ModelInstance,
    pub data: Arc<Dataset>,
    pub dataset_label: String,
    pub phases: Vec<PhasePlan>,
    pub sampler: SamplerConfig,
    /// One generator per phase, in order.
    pub masks: Vec<Box<dyn MaskGenerator>>,
    pub mask_label: String,
    pub goal_label: String,
    /// A scripted goal sampler (sampling then runs on the job thread without prefetch).
    pub goal_fn: Option<Box<dyn GoalIndexFn + Send>>,
    pub checkpoint_every: u64,
    /// The model's step count before this job (resume).
    pub start_step: u64,
    pub header: CheckpointHeader,
    pub eval: Option<EvalPlan>,
    pub runs_root: PathBuf,
    pub run_name: String,
    /// (file name, source) of the script that started it, copied into the run directory.
    pub script: Option<(String, String)>,
    pub run_json: Value,
}

/// What a job leaves when it ends: its model back (when it had one) and how training went.
pub struct Finished {
    pub model: Option<ModelInstance>,
    pub result: Result<Report, String>,
}

pub struct Report {
    pub outcome: TrainOutcome,
    pub run_dir: PathBuf,
    pub start_step: u64,
    pub phases: Vec<String>,
}

pub type Prepare = Box<dyn FnOnce(&Job) -> Result<Plan, String> + Send>;
pub type ProgressFn = Arc<Mutex<Box<dyn FnMut(&Progress) + Send>>>;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Info,
    Warn,
    Error,
}

pub type LogFn = Arc<dyn Fn(Severity, &str) + Send + Sync>;

/// Where a job reports besides its view.
#[derive(Clone, Default)]
pub struct Sinks {
    /// The headless progress line.
    pub progress: Option<ProgressFn>,
    /// Start/finish/failure notices (the TUI's log).
    pub log: Option<LogFn>,
    /// Steps between weight publications (0: only at the end).
    pub weights_every: u64,
}

pub struct Job {
    pub id: u64,
    pub name: String,
    /// The model object it trains (a script `Model`'s uid; 0 for none): a pane showing that
    /// model takes the job's weights.
    pub model_uid: u64,
    view: Mutex<JobView>,
    pub pause: AtomicBool,
    pub cancel: Arc<AtomicBool>,
    pub weights: Mailbox<Weights>,
    finished: Mutex<Option<Finished>>,
    done: AtomicBool,
    version: Arc<AtomicU64>,
    handle: Mutex<Option<JoinHandle<()>>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Job {
    pub fn view(&self) -> JobView {
        lock(&self.view).clone()
    }

    fn update(&self, f: impl FnOnce(&mut JobView)) {
        f(&mut lock(&self.view));
        self.version.fetch_add(1, Ordering::Release);
    }

    /// The thread has ended (its result may still wait in [`Self::take_finished`]).
    pub fn is_done(&self) -> bool {
        self.done.load(Ordering::Acquire)
    }

    pub fn take_finished(&self) -> Option<Finished> {
        lock(&self.finished).take()
    }

    /// Pauses a running job or resumes a paused one; returns whether it is paused now.
    pub fn toggle_pause(&self) -> bool {
        let p = !self.pause.load(Ordering::Relaxed);
        self.pause.store(p, Ordering::Relaxed);
        p
    }

    /// Asks the job to stop at its next step (it writes `last.augur` first).
    pub fn request_cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
        self.pause.store(false, Ordering::Relaxed);
    }

    /// Waits for the thread to end.
    pub fn join(&self) {
        if let Some(h) = lock(&self.handle).take() {
            let _ = h.join();
        }
    }
}

/// Every job of a workbench (or a headless session), newest last.
#[derive(Default)]
pub struct JobBoard {
    jobs: Mutex<Vec<Arc<Job>>>,
    version: Arc<AtomicU64>,
    next_id: AtomicU64,
}

impl JobBoard {
    pub fn jobs(&self) -> Vec<Arc<Job>> {
        lock(&self.jobs).clone()
    }

    pub fn get(&self, id: u64) -> Option<Arc<Job>> {
        lock(&self.jobs).iter().find(|j| j.id == id).cloned()
    }

    pub fn newest(&self) -> Option<Arc<Job>> {
        lock(&self.jobs).last().cloned()
    }

    /// Bumped by every change of any job's view: watchers redraw when it moves.
    pub fn version(&self) -> u64 {
        self.version.load(Ordering::Acquire)
    }

    pub fn active(&self) -> usize {
        lock(&self.jobs).iter().filter(|j| !j.is_done()).count()
    }

    /// Stops every running job and waits for them (quit, end of a headless script).
    pub fn cancel_all_and_join(&self) {
        let jobs = self.jobs();
        for j in &jobs {
            j.request_cancel();
        }
        for j in &jobs {
            j.join();
        }
    }

    /// Starts a job: `prepare` runs on the job's thread, then the training loop.
    pub fn spawn(&self, name: &str, model_uid: u64, prepare: Prepare, sinks: Sinks) -> Arc<Job> {
        let id = self.next_id.fetch_add(1, Ordering::Relaxed) + 1;
        let job = Arc::new(Job {
            id,
            name: name.to_string(),
            model_uid,
            view: Mutex::new(JobView { id, run: name.to_string(), state: TrainState::Preparing, ..Default::default() }),
            pause: AtomicBool::new(false),
            cancel: Arc::new(AtomicBool::new(false)),
            weights: Mailbox::default(),
            finished: Mutex::new(None),
            done: AtomicBool::new(false),
            version: self.version.clone(),
            handle: Mutex::new(None),
        });
        {
            let mut jobs = lock(&self.jobs);
            let finished = jobs.iter().filter(|j| j.is_done()).count();
            if finished >= KEEP_FINISHED
                && let Some(i) = jobs.iter().position(|j| j.is_done())
            {
                jobs.remove(i);
            }
            jobs.push(job.clone());
        }
        let j = job.clone();
        let handle = std::thread::Builder::new().name(format!("augur-job-{id}")).spawn(move || {
            // Training yields to the workbench's interactive work (rollouts, drawing).
            crate::priority::lower_for_training();
            let finished = run(&j, prepare, &sinks);
            let (state, message) = match &finished.result {
                Ok(r) => match &r.outcome.status {
                    TrainStatus::Completed => (TrainState::Done, None),
                    TrainStatus::Cancelled => {
                        (TrainState::Stopped, Some(format!("cancelled at step {}", r.outcome.step)))
                    }
                    TrainStatus::Diverged { step, phase, metric, value } => {
                        (TrainState::Failed, Some(format!("{metric} is {value} at step {step} ({phase})")))
                    }
                },
                Err(e) => (TrainState::Failed, Some(e.clone())),
            };
            if let Some(log) = &sinks.log {
                let (sev, text) = match (&finished.result, &message) {
                    (Ok(r), None) => (Severity::Info, done_line(&j.name, r)),
                    (_, Some(m)) => (
                        if state == TrainState::Stopped { Severity::Warn } else { Severity::Error },
                        format!("job {} {}: {m}", j.id, j.name),
                    ),
                    (Err(_), None) => unreachable!("a failed job has a message"),
                };
                log(sev, &text);
            }
            j.update(|v| {
                v.state = state;
                v.message = message;
                v.eta_s = Some(0.0);
            });
            *lock(&j.finished) = Some(finished);
            j.done.store(true, Ordering::Release);
            j.version.fetch_add(1, Ordering::Release);
        });
        match handle {
            Ok(h) => *lock(&job.handle) = Some(h),
            Err(e) => {
                job.update(|v| {
                    v.state = TrainState::Failed;
                    v.message = Some(format!("cannot start a thread: {e}"));
                });
                job.done.store(true, Ordering::Release);
            }
        }
        job
    }
}

fn done_line(name: &str, r: &Report) -> String {
    let loss = r.outcome.final_metrics.iter().rev().find(|(k, _)| k.ends_with("/loss")).map(|(_, v)| *v);
    format!(
        "training {name} done: {} steps{}, {:.1} s -> {}",
        r.outcome.step - r.start_step,
        loss.map(|l| format!(", loss {l:.4}")).unwrap_or_default(),
        r.outcome.wall_s,
        r.run_dir.display()
    )
}

/// The job thread: prepare, open the run directory, train, write the summary.
fn run(job: &Job, prepare: Prepare, sinks: &Sinks) -> Finished {
    let plan = match prepare(job) {
        Ok(p) => p,
        Err(e) => return Finished { model: None, result: Err(e) },
    };
    let Plan {
        mut model,
        data,
        dataset_label,
        phases,
        mut sampler,
        masks,
        mask_label,
        goal_label,
        mut goal_fn,
        checkpoint_every,
        start_step,
        mut header,
        eval,
        runs_root,
        run_name,
        script,
        run_json,
    } = plan;
    let desc = model.description().clone();
    // The statistics are fixed before the loop (the loop would compute the same ones), so the
    // live weights this job publishes carry them from the first step.
    let mode = match StateNormalization::from_config(&desc.id, &desc.config) {
        Ok(m) => m,
        Err(e) => return Finished { model: Some(model), result: Err(e) },
    };
    if mode == StateNormalization::MeanStd && sampler.normalization.is_none() {
        match header.normalization.take() {
            Some(n) => sampler.normalization = Some(Arc::new(n)),
            None => match Normalization::from_dataset(&data, &sampler.projection) {
                Ok(n) => sampler.normalization = Some(Arc::new(n)),
                Err(e) => return Finished { model: Some(model), result: Err(e) },
            },
        }
    }
    let normalization = sampler.normalization.clone();
    let mut eval = eval;
    if let Some(e) = eval.as_mut()
        && e.opts.normalization.is_none()
    {
        e.opts.normalization = normalization.clone();
    }
    let names: Vec<String> = phases.iter().map(|p| p.phase.clone()).collect();
    job.update(|v| {
        v.phases = names.clone();
        v.curves = vec![vec![]; names.len()];
        // A phase that only the clock ends counts from its first progress report on.
        let known = |p: &PhasePlan| if p.budget.is_some() && p.steps == u64::MAX { 0 } else { p.steps };
        v.total = phases.iter().fold(0u64, |t, p| t.saturating_add(known(p)));
        v.dataset = dataset_label.clone();
        v.mask = mask_label.clone();
        v.goal = goal_label.clone();
        v.state = TrainState::Running;
    });
    let mut run = match RunDir::create(&runs_root, &run_name) {
        Ok(r) => r,
        Err(e) => {
            let e = format!("cannot create a run directory in {}: {e}", runs_root.display());
            return Finished { model: Some(model), result: Err(e) };
        }
    };
    let wrote = (|| -> std::io::Result<()> {
        if let Some((file, src)) = &script {
            run.copy_script(file, src)?;
        }
        run.write_json("run.json", &run_json)
    })();
    if let Err(e) = wrote {
        return Finished { model: Some(model), result: Err(format!("{}: {e}", run.path.display())) };
    }
    let run_dir = run.path.clone();
    job.update(|v| v.run_dir = Some(run_dir.clone()));

    let mut masks = masks;
    masks.reverse();
    let mut next_mask = move || masks.pop().unwrap_or_else(|| Box::new(KeepAll) as Box<dyn MaskGenerator>);
    let cancel = job.cancel.clone();
    let eval_every = eval.as_ref().map(|e| e.every.max(1));
    let mut eval_fn = |m: &mut ModelInstance| -> Result<(f64, Vec<(String, f64)>), String> {
        let Some(plan) = eval.as_mut() else { return Ok((0.0, vec![])) };
        let r = crate::runs::eval::evaluate_seeds(m, &mut plan.envs, &plan.opts, &[0], &mut |_| {}, &cancel)?;
        let mut ms = vec![
            ("score".to_string(), r.mean_score),
            ("success_rate".into(), r.success_rate),
            ("episodes".into(), r.episodes.len() as f64),
        ];
        if let Some(d) = r.final_distance {
            ms.push(("final_distance".into(), d));
        }
        Ok((r.mean_score, ms))
    };
    let mut observer = JobObserver {
        job,
        start_step,
        started: Instant::now(),
        rate_mark: (Instant::now(), 0),
        weights_every: sinks.weights_every,
        normalization: normalization.clone(),
        mask: header.mask.clone(),
        template: (!data.is_empty()).then(|| data.observation(0).to_vec()),
    };
    // A phase with a wall-clock budget has no fixed length: the board shows its projection.
    let plans = phases.clone();
    let spec = TrainSpec {
        phases,
        sampler,
        mask: &mut next_mask,
        checkpoint_every: checkpoint_every.max(1),
        start_step,
        header,
        prefetch: goal_fn.is_none(),
        eval: eval_every.map(|every| EvalHook { every, run: &mut eval_fn }),
        goal_fn: goal_fn.as_deref_mut().map(|g| g as &mut dyn GoalIndexFn),
        observer: Some(&mut observer),
    };
    let progress = sinks.progress.clone();
    let mut report = |p: &Progress| {
        if plans.iter().any(|q| q.budget.is_some()) {
            // Later timed phases are assumed to run at this phase's rate until they start.
            let rate = (p.done > 0).then(|| p.done as f64 / p.elapsed.as_secs_f64().max(1e-9));
            job.update(|v| {
                let after = plans.iter().skip(v.phase + 1).fold(0u64, |t, q| t.saturating_add(q.expected_steps(rate)));
                v.total = (v.step - p.done.min(v.step)).saturating_add(p.total).saturating_add(after);
            });
        }
        if let Some(f) = &progress {
            (lock(f))(p)
        }
    };
    let outcome = match train::train(&mut model, data, spec, &mut run, &mut report, &job.cancel) {
        Ok(o) => o,
        Err(e) => {
            run.set_failure(&e);
            return Finished { model: Some(model), result: Err(e) };
        }
    };
    let summary = summary_json(&desc.id, start_step, &outcome);
    if let Err(e) = run.write_json("summary.json", &summary) {
        return Finished { model: Some(model), result: Err(format!("{}: {e}", run.path.display())) };
    }
    if let Ok(bytes) = model.save() {
        job.weights.put(Weights {
            bytes,
            label: format!("trained {} steps", outcome.step),
            normalization: outcome.normalization.clone(),
            mask: observer.mask.clone(),
            step: outcome.step,
            template: observer.template.clone(),
        });
        job.version.fetch_add(1, Ordering::Release);
    }
    Finished { model: Some(model), result: Ok(Report { outcome, run_dir, start_step, phases: names }) }
}

fn summary_json(model_id: &str, start_step: u64, outcome: &TrainOutcome) -> Value {
    let metrics: serde_json::Map<String, Value> =
        outcome.final_metrics.iter().map(|(k, v)| (k.clone(), json!(v))).collect();
    let mut summary = json!({
        "kind": "train",
        "status": outcome.status.name(),
        "model": model_id,
        "start_step": start_step,
        "step": outcome.step,
        "final_metrics": metrics,
        "best": outcome.best.as_ref().map(|(s, v, c)| json!({ "step": s, "value": v, "criterion": c })),
        "last_checkpoint_step": outcome.last_checkpoint,
        "wall_s": outcome.wall_s,
    });
    if let TrainStatus::Diverged { step, phase, metric, value } = &outcome.status {
        summary["diverged"] = json!({ "step": step, "phase": phase, "metric": metric, "value": value.to_string() });
    }
    summary
}

/// Turns the loop's step reports into the job's view, holds the loop while paused and
/// publishes weights every `weights_every` steps.
struct JobObserver<'a> {
    job: &'a Job,
    start_step: u64,
    started: Instant,
    rate_mark: (Instant, u64),
    weights_every: u64,
    normalization: Option<Arc<Normalization>>,
    mask: Option<String>,
    template: Option<Vec<f32>>,
}

impl TrainObserver for JobObserver<'_> {
    fn step(
        &mut self,
        model: &mut ModelInstance,
        phase_index: usize,
        _phase: &str,
        step: u64,
        metrics: &[(String, f64)],
    ) {
        let job_step = step - self.start_step;
        let get = |k: &str| metrics.iter().find(|(n, _)| n == k).map(|x| x.1);
        let loss = get("loss").or(metrics.first().map(|x| x.1));
        let dt = self.rate_mark.0.elapsed().as_secs_f64();
        let mut rate = None;
        if dt > 0.5 {
            rate = Some((job_step - self.rate_mark.1) as f64 / dt);
            self.rate_mark = (Instant::now(), job_step);
        }
        let started = self.started;
        self.job.update(|v| {
            v.phase = phase_index;
            v.step = job_step;
            v.state = TrainState::Running;
            if let Some(l) = loss {
                v.last_loss = Some(l);
                if let Some(c) = v.curves.get_mut(phase_index) {
                    push_thinned(c, (job_step as f64, l));
                }
            }
            v.lr = get("lr").or(v.lr);
            v.steps_per_sec = match rate {
                Some(r) => r,
                None if v.steps_per_sec == 0.0 => job_step as f64 / started.elapsed().as_secs_f64().max(1e-6),
                None => v.steps_per_sec,
            };
            v.eta_s = (v.steps_per_sec > 0.0).then(|| v.total.saturating_sub(v.step) as f64 / v.steps_per_sec);
        });
        if self.weights_every > 0
            && job_step.is_multiple_of(self.weights_every)
            && let Ok(bytes) = model.save()
        {
            self.job.weights.put(Weights {
                bytes,
                label: format!("training step {step}"),
                normalization: self.normalization.clone(),
                mask: self.mask.clone(),
                step,
                template: self.template.clone(),
            });
        }
        // Paused: hold the loop here (the cancel flag still ends it).
        while self.job.pause.load(Ordering::Relaxed) && !self.job.cancel.load(Ordering::Relaxed) {
            if self.job.view().state != TrainState::Paused {
                self.job.update(|v| v.state = TrainState::Paused);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn evaluating(&mut self, on: bool) {
        self.job.update(|v| v.evaluating = on);
    }

    fn evaluated(&mut self, step: u64, score: f64, metrics: &[(String, f64)]) {
        let get = |k: &str| metrics.iter().find(|(n, _)| n == k).map(|x| x.1);
        let e = EvalScore {
            score,
            success_rate: get("success_rate").unwrap_or(0.0),
            episodes: get("episodes").unwrap_or(0.0) as usize,
            step: step - self.start_step,
        };
        self.job.update(|v| {
            if v.best_eval.is_none_or(|b| e.score > b.score) {
                v.best_eval = Some(e);
            }
            v.last_eval = Some(e);
        });
    }
}
