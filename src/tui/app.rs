//! The application state, input handling (`handle_*`) and the pure-ish view (`draw`). The app
//! talks to workers only through channels and mailboxes; it is generic over the ratatui
//! backend (tests use `TestBackend`).

use super::keys::{Action, Keymap};
use super::layout;
use super::script::{BackendFactory, ScriptEvent, ScriptFailure, ScriptReq, ScriptWorker, WorkbenchCmd};
pub use super::state::{Modal, Pane, PickKind, PromptPurpose, Repl, ReplKind, Side};
use super::theme::Theme;
use super::worker::{self, EventSink, Level, Mailbox, RolloutCmd, RolloutView, TrainView, Worker};
use crate::core::jobs::{JobBoard, LogFn, Severity};
use crate::core::workbench::{ChosenDataset, TrainRequest};
use crate::core::{ShownModel, Workbench, data_paths, pretrained};
use crate::plugin_host::Registry;
use ratatui::crossterm::event::{
    Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers, MouseButton, MouseEvent, MouseEventKind,
};
use ratatui::layout::Rect;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, TrySendError};

const LOG_CAP: usize = 5000;

/// How the app is put together; everything a test may want to replace.
pub struct AppConfig {
    pub registry: Arc<Registry>,
    pub theme: Theme,
    pub keymap: Keymap,
    pub mouse: bool,
    pub backend: BackendFactory,
    pub history_path: Option<PathBuf>,
    /// Start the workers (false in pure view tests).
    pub workers: bool,
    pub train_steps: u64,
    /// Where the run directories of key-started jobs go.
    pub runs_root: PathBuf,
}

pub struct App {
    pub theme: Theme,
    pub keymap: Keymap,
    pub mouse: bool,
    pub registry: Arc<Registry>,
    pub focus: Pane,
    pub last_focus: Pane,
    pub zoomed: bool,
    pub layout: usize,
    pub modal: Option<Modal>,
    pub log: VecDeque<(Level, String)>,
    pub log_scroll: usize,
    pub repl: Repl,
    pub rollout: RolloutView,
    /// The comparison model's rollout (B), when comparing; same env, seed and goal as A.
    pub compare: Option<RolloutView>,
    /// The selected job's view (the Training pane), and a few other jobs' for comparison.
    pub train: TrainView,
    pub past_runs: Vec<TrainView>,
    /// The workbench core: job board, dataset / mask / goal sampler keys train with.
    pub core: Workbench,
    /// The job the Training pane shows (`None`: the newest).
    pub selected_job: Option<u64>,
    board_seen: u64,
    pub env_id: Option<String>,
    pub model_id: Option<String>,
    /// The plugin id and config of a checkpoint loaded onto the pane: `t` trains a model built
    /// like it (the job's weights must fit the pane's model).
    pub pane_checkpoint: Option<(String, serde_json::Value)>,
    pub quit: bool,
    pub dirty: bool,
    pub rects: Vec<(Pane, Rect)>,
    pub train_steps: u64,
    rollout_box: Arc<Mailbox<RolloutView>>,
    rollout_worker: Option<Worker<RolloutCmd>>,
    compare_box: Arc<Mailbox<RolloutView>>,
    compare_worker: Option<Worker<RolloutCmd>>,
    workers: bool,
    script: Option<ScriptWorker>,
    events: EventSink,
    events_rx: Receiver<worker::Event>,
    sent_size: (u16, u16),
    sent_size_b: (u16, u16),
    dropped_seen: u64,
    /// Steps of a script rollout waiting for room in the rollout worker's queue: they must all
    /// arrive, in order, or the pane's copy of the episode drifts from the script's.
    mirror_backlog: VecDeque<RolloutCmd>,
    /// The pretrained checkpoints the open model picker lists (label, file).
    picker_checkpoints: Vec<(String, PathBuf)>,
}

/// Mirrored steps held back at most; beyond this the pane stops following (and says so).
const MAX_MIRROR_BACKLOG: usize = 100_000;

/// The quit confirmation's text once the job it warned about has ended.
pub const QUIT_NOTHING_RUNS: &str = "the job has ended; nothing runs now";

impl App {
    pub fn new(cfg: AppConfig) -> Self {
        let (events, events_rx) = EventSink::channel(1024);
        let rollout_box = Arc::new(Mailbox::default());
        let rollout_worker = cfg.workers.then(|| worker::spawn_rollout(rollout_box.clone(), events.clone()));
        let history: Vec<String> = cfg
            .history_path
            .as_ref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .map(|s| s.lines().map(|l| l.replace("\\n", "\n")).collect())
            .unwrap_or_default();
        let board = Arc::new(JobBoard::default());
        let script = cfg.workers.then(|| ScriptWorker::spawn(cfg.backend, board.clone()));
        let mut app = Self {
            theme: cfg.theme,
            keymap: cfg.keymap,
            mouse: cfg.mouse,
            registry: cfg.registry,
            focus: Pane::Rollout,
            last_focus: Pane::Rollout,
            zoomed: false,
            layout: 0,
            modal: None,
            log: VecDeque::new(),
            log_scroll: 0,
            repl: Repl {
                editor: Repl::new_editor(),
                history,
                hist_pos: None,
                output: vec![],
                completions: vec![],
                next_id: 1,
                running: None,
                history_path: cfg.history_path,
                engine: "starting".into(),
            },
            rollout: RolloutView { speed: 10.0, ..Default::default() },
            compare: None,
            train: TrainView::default(),
            past_runs: vec![],
            core: Workbench::new(board, cfg.runs_root),
            selected_job: None,
            mirror_backlog: VecDeque::new(),
            picker_checkpoints: Vec::new(),
            board_seen: 0,
            env_id: None,
            model_id: None,
            pane_checkpoint: None,
            quit: false,
            dirty: true,
            rects: vec![],
            train_steps: cfg.train_steps,
            rollout_box,
            rollout_worker,
            compare_box: Arc::new(Mailbox::default()),
            compare_worker: None,
            workers: cfg.workers,
            script,
            events,
            events_rx,
            sent_size: (0, 0),
            sent_size_b: (0, 0),
            dropped_seen: 0,
        };
        let (ne, nm) = (app.registry.envs().count(), app.registry.models().count());
        app.push_log(
            Level::Info,
            format!("augur workbench: {ne} envs, {nm} models. e: pick env, m: pick model, s: step, t: train, ?: keys"),
        );
        for p in app.registry.problems.clone() {
            app.push_log(Level::Warn, p.to_string());
        }
        app
    }

    pub fn push_log(&mut self, level: Level, msg: impl Into<String>) {
        for line in msg.into().lines() {
            if self.log.len() >= LOG_CAP {
                self.log.pop_front();
            }
            self.log.push_back((level, line.to_string()));
        }
        self.dirty = true;
    }

    /// Test hooks: put a view in place as if a worker had sent it.
    pub fn set_rollout_view(&mut self, v: RolloutView) {
        self.rollout = v;
        self.dirty = true;
    }
    pub fn set_train_view(&mut self, v: TrainView) {
        self.train = v;
        self.dirty = true;
    }
    /// Test hook: the comparison side's view (None leaves comparison mode's drawing).
    pub fn set_compare_view(&mut self, v: Option<RolloutView>) {
        self.compare = v;
        self.dirty = true;
    }

    pub fn comparing(&self) -> bool {
        self.compare.is_some()
    }

    /// The views drawn side by side in the rollout pane, in order.
    pub fn sides(&self) -> Vec<(Side, &RolloutView)> {
        std::iter::once((Side::A, &self.rollout)).chain(self.compare.as_ref().map(|v| (Side::B, v))).collect()
    }

    pub fn training_active(&self) -> bool {
        self.core.board.active() > 0
    }

    /// The job the Training pane shows: the selected one, else the newest.
    pub fn shown_job(&self) -> Option<Arc<crate::core::Job>> {
        self.selected_job.and_then(|id| self.core.board.get(id)).or_else(|| self.core.board.newest())
    }

    /// Log lines of jobs, into this app's log.
    fn job_log(&self) -> LogFn {
        let events = self.events.clone();
        Arc::new(move |sev, msg: &str| {
            let level = match sev {
                Severity::Info => Level::Info,
                Severity::Warn => Level::Warn,
                Severity::Error => Level::Error,
            };
            events.log(level, msg)
        })
    }

    /// The board's news: the shown job's view, the other jobs' curves, and the weights of any
    /// job training the model on the Rollout pane.
    fn pump_jobs(&mut self) {
        let version = self.core.board.version();
        if version == self.board_seen {
            return;
        }
        self.board_seen = version;
        let shown = self.shown_job();
        if let Some(j) = &shown {
            let v = j.view();
            if self.train != v {
                self.train = v;
            }
        }
        let jobs = self.core.board.jobs();
        let shown_id = shown.as_ref().map(|j| j.id);
        let mut past: Vec<TrainView> =
            jobs.iter().rev().filter(|j| Some(j.id) != shown_id).take(3).map(|j| j.view()).collect();
        past.reverse();
        self.past_runs = past;
        for j in jobs {
            let follows = j.model_uid == self.rollout.model_uid
                && self.rollout.model_id.as_deref().is_some_and(|m| j.name.starts_with(&format!("{m}@")));
            if follows && let Some(w) = j.weights.take() {
                self.send(RolloutCmd::Weights(Box::new(w)));
            }
        }
        self.dirty = true;
    }

    fn script_busy(&self) -> bool {
        self.script.as_ref().is_some_and(|s| s.is_busy())
    }

    /// Hands queued mirror steps to the rollout worker while its queue has room.
    fn flush_mirror(&mut self) {
        let Some(w) = &self.rollout_worker else {
            self.mirror_backlog.clear();
            return;
        };
        while let Some(c) = self.mirror_backlog.pop_front() {
            if let Err(TrySendError::Full(c)) = w.tx.try_send(c) {
                self.mirror_backlog.push_front(c);
                break;
            }
        }
    }

    fn send(&mut self, c: RolloutCmd) {
        self.send_to(Side::A, c);
    }

    fn send_to(&mut self, side: Side, c: RolloutCmd) {
        let w = match side {
            Side::A => &self.rollout_worker,
            Side::B => &self.compare_worker,
        };
        if let Some(w) = w
            && w.tx.try_send(c).is_err()
        {
            self.push_log(Level::Warn, format!("the rollout worker ({side:?}) is busy; command dropped"));
        }
    }

    /// Sends a rollout control to both sides of a comparison (just A otherwise): that is what
    /// keeps them on the same seed, goal and step.
    fn send_all(&mut self, c: RolloutCmd) {
        if self.compare_worker.is_some() {
            self.send_to(Side::B, c.clone());
        }
        self.send_to(Side::A, c);
    }

    /// Play or pause. In a comparison both sides get the same explicit state (a toggle could
    /// leave one playing and one paused after an episode end).
    fn play_pause(&mut self) {
        match &self.compare {
            Some(b) => {
                let play = !(self.rollout.playing || b.playing);
                self.send_all(RolloutCmd::Play(play));
            }
            None => self.send(RolloutCmd::TogglePlay),
        }
    }

    /// Drains worker mailboxes and events. Returns true when something changed.
    pub fn pump(&mut self) -> bool {
        if let Some(v) = self.rollout_box.take()
            && self.rollout != v
        {
            self.rollout = v;
            self.dirty = true;
        }
        if let Some(v) = self.compare_box.take()
            && self.compare_worker.is_some()
            && self.compare.as_ref() != Some(&v)
        {
            self.compare = Some(v);
            self.dirty = true;
        }
        self.pump_jobs();
        self.flush_mirror();
        while let Ok(e) = self.events_rx.try_recv() {
            match e {
                worker::Event::Log(l, m) => self.push_log(l, m),
                worker::Event::GoalPicked(g) => self.send_all(RolloutCmd::SetGoal(Some(g))),
            }
        }
        let dropped = self.events.dropped.load(Ordering::Relaxed);
        if dropped != self.dropped_seen {
            self.dropped_seen = dropped;
            self.push_log(Level::Warn, format!("{dropped} log lines were dropped (log flood)"));
        }
        let mut script_events = vec![];
        if let Some(s) = &self.script {
            while let Ok(e) = s.rx.try_recv() {
                script_events.push(e);
            }
        }
        for e in script_events {
            self.on_script_event(e);
        }
        // A job that ends while the user is asked whether to quit: say so, not "running".
        let busy = self.training_active() || self.script_busy();
        if let Some(Modal::ConfirmQuit(what)) = &mut self.modal
            && !busy
            && what != QUIT_NOTHING_RUNS
        {
            *what = QUIT_NOTHING_RUNS.into();
            self.dirty = true;
        }
        self.dirty
    }

    fn on_script_event(&mut self, e: ScriptEvent) {
        self.dirty = true;
        match e {
            ScriptEvent::Ready(name) => self.repl.engine = name,
            ScriptEvent::Started(id) => self.repl.running = Some(id),
            ScriptEvent::Value(_, v) => {
                self.repl.running = None;
                if !v.is_empty() {
                    self.repl.output.push((ReplKind::Value, v));
                }
            }
            ScriptEvent::Error(_, f) => {
                self.repl.running = None;
                self.push_error(&f);
            }
            ScriptEvent::Print(s) => {
                self.repl.output.push((ReplKind::Print, s.clone()));
                self.push_log(Level::Print, s);
            }
            ScriptEvent::Completions(prefix, items) => self.apply_completions(&prefix, items),
            ScriptEvent::Workbench(c) => self.workbench(c),
        }
        let n = self.repl.output.len();
        if n > 2000 {
            self.repl.output.drain(..n - 2000);
        }
    }

    fn push_error(&mut self, f: &ScriptFailure) {
        self.repl.output.push((ReplKind::Error, format!("error at {}:{}: {}", f.line, f.column, f.message)));
        if !f.snippet.is_empty() {
            self.repl.output.push((ReplKind::Error, format!("  {}", f.snippet)));
            self.repl.output.push((ReplKind::Error, format!("  {}^", " ".repeat(f.column.saturating_sub(1)))));
        }
    }

    fn apply_completions(&mut self, prefix: &str, items: Vec<String>) {
        if self.repl.word_before_cursor() != prefix {
            return;
        }
        match items.len() {
            0 => self.repl.completions = vec![],
            1 => {
                let add: String = items[0].chars().skip(prefix.chars().count()).collect();
                if items[0].starts_with(prefix) {
                    self.insert_str(&add);
                }
                self.repl.completions = vec![];
            }
            _ => {
                let common = items.iter().skip(1).fold(items[0].clone(), |acc, s| {
                    acc.chars().zip(s.chars()).take_while(|(a, b)| a == b).map(|(a, _)| a).collect()
                });
                if common.len() > prefix.len() && common.starts_with(prefix) {
                    let add: String = common.chars().skip(prefix.chars().count()).collect();
                    self.insert_str(&add);
                }
                self.repl.completions = items;
            }
        }
    }

    /// Runs a workbench command from a script or a key.
    pub fn workbench(&mut self, c: WorkbenchCmd) {
        match c {
            WorkbenchCmd::Env(id) => self.pick_env(&id),
            WorkbenchCmd::Model(id) => self.pick_model(&id),
            WorkbenchCmd::Step(n) => self.send_all(RolloutCmd::Step(n)),
            WorkbenchCmd::Reset(s) => self.send_all(RolloutCmd::Reset(s)),
            WorkbenchCmd::Play(p) => self.send_all(RolloutCmd::Play(p)),
            WorkbenchCmd::Goal(g) => self.send_all(RolloutCmd::SetGoal(Some(g))),
            WorkbenchCmd::Train(n) => {
                self.train_steps = n.max(1);
                self.start_training();
            }
            WorkbenchCmd::Checkpoint(p) => self.load_checkpoint(PathBuf::from(p)),
            WorkbenchCmd::Compare(what) => self.start_compare(&what),
            WorkbenchCmd::CompareOff => self.stop_compare(),
            WorkbenchCmd::ShowModel(m) => self.show_model(*m),
            WorkbenchCmd::Mirror(m) => {
                if self.mirror_backlog.len() >= MAX_MIRROR_BACKLOG {
                    self.push_log(
                        Level::Warn,
                        "the Rollout pane fell too far behind the script's rollout; show(ro) again to catch up",
                    );
                    self.mirror_backlog.clear();
                } else {
                    self.mirror_backlog.push_back(RolloutCmd::Mirror(m));
                }
                self.flush_mirror();
            }
            WorkbenchCmd::UseDataset { label, path, data } => {
                self.push_log(Level::Info, format!("t trains on {label} now"));
                self.core.dataset = Some(ChosenDataset { label, path, data });
            }
            WorkbenchCmd::UseMask(m) => {
                self.push_log(Level::Info, format!("t trains with {} now", m.label));
                self.modal = Some(Modal::Mask { label: m.label.clone(), rows: m.preview.clone() });
                self.core.mask = Some(m);
            }
            WorkbenchCmd::UseGoal(g) => {
                self.push_log(Level::Info, format!("t trains with goal sampler {} now", g.label()));
                self.core.goal = Some(g);
            }
            WorkbenchCmd::PreviewMask { label, rows } => self.modal = Some(Modal::Mask { label, rows }),
            WorkbenchCmd::SelectJob(id) => {
                if self.core.board.get(id).is_some() {
                    self.selected_job = Some(id);
                    self.board_seen = 0;
                    self.set_focus(Pane::Training);
                } else {
                    self.push_log(Level::Warn, format!("no job {id}"));
                }
            }
        }
    }

    /// `show(m)`: the Rollout pane steps this model (loading the env it was trained for when
    /// the panes have none), and a job training it streams its weights there.
    fn show_model(&mut self, m: ShownModel) {
        let factory = match self.registry.model(&m.plugin_id) {
            Ok(f) => f.clone(),
            Err(e) => return self.push_log(Level::Error, format!("show: {e}")),
        };
        let have_env = self.rollout.env_id.clone().or_else(|| self.env_id.clone());
        match (&have_env, &m.env_id) {
            (None, Some(id)) => self.pick_env(id),
            (None, None) => {
                return self.push_log(
                    Level::Warn,
                    format!("show: {} was not trained for an env; pick one (e) first", m.label),
                );
            }
            (Some(have), Some(want)) if have != want => {
                self.push_log(Level::Warn, format!("show: {} was trained for {want}; the panes show {have}", m.label))
            }
            _ => {}
        }
        self.model_id = Some(m.plugin_id.clone());
        self.pane_checkpoint = None;
        let mut kept = m.clone();
        kept.weights = None;
        self.core.shown = Some(kept);
        // The job's newest weights come next (the pane takes them on the next pump).
        self.board_seen = 0;
        self.send(RolloutCmd::Show(factory, Box::new(m)));
        self.resync_compare();
    }

    /// Loads a second model (a registry id, else a checkpoint file) into its own env instance
    /// and rollout worker, then resets both sides with A's seed and goal.
    pub fn start_compare(&mut self, what: &str) {
        let Some(env_id) = self.rollout.env_id.clone().or_else(|| self.env_id.clone()) else {
            return self.push_log(
                Level::Warn,
                "compare: load an env (e) and a model (m) first; the second model runs beside the first",
            );
        };
        let env = match self.registry.env(&env_id) {
            Ok(f) => f.clone(),
            Err(e) => return self.push_log(Level::Error, format!("compare: {e}")),
        };
        let load = match self.registry.model(what) {
            Ok(m) => RolloutCmd::LoadModel(m.clone()),
            Err(_) if std::path::Path::new(what).is_file() => {
                RolloutCmd::LoadCheckpoint(PathBuf::from(what), self.registry.models().cloned().collect())
            }
            Err(_) => {
                let ids: Vec<String> = self.registry.models().map(|m| m.id.clone()).collect();
                return self.push_log(
                    Level::Error,
                    format!(
                        "compare: '{what}' is neither a model id ({}) nor a checkpoint file",
                        if ids.is_empty() { "none loaded".into() } else { ids.join(", ") }
                    ),
                );
            }
        };
        if !self.workers {
            return;
        }
        if self.compare_worker.is_none() {
            // A fresh mailbox, so nothing a previous comparison's worker left behind shows up.
            self.compare_box = Arc::new(Mailbox::default());
            self.compare_worker = Some(worker::spawn_rollout(self.compare_box.clone(), self.events.with_prefix("B: ")));
            self.sent_size_b = (0, 0);
        }
        let (a_clock, b_clock) = (
            self.rollout_worker.as_ref().map(|w| w.clock.clone()),
            self.compare_worker.as_ref().map(|w| w.clock.clone()),
        );
        self.send_to(Side::B, RolloutCmd::LoadEnv(env));
        self.send_to(Side::B, load);
        self.send_to(Side::B, RolloutCmd::Speed(self.rollout.speed));
        self.send_to(Side::B, RolloutCmd::Peer(a_clock));
        self.send_to(Side::A, RolloutCmd::Peer(b_clock));
        self.send_all(RolloutCmd::Play(false));
        self.send_all(RolloutCmd::Reset(Some(self.rollout.seed)));
        if self.rollout.goal_set_by_user {
            self.send_all(RolloutCmd::SetGoal(Some(self.rollout.goal.clone())));
        }
        self.send_to(Side::B, RolloutCmd::SetCursor(self.rollout.cursor.clone()));
        self.compare = Some(RolloutView {
            model_id: Some(what.to_string()),
            env_id: Some(env_id),
            speed: self.rollout.speed,
            weights: "loading".into(),
            ..Default::default()
        });
        self.push_log(
            Level::Info,
            format!(
                "comparing A {} with B {what} on seed {} (`compare off` or {} leaves)",
                self.rollout.model_id.as_deref().unwrap_or("random actions"),
                self.rollout.seed,
                self.keymap.hint(Action::Compare)
            ),
        );
    }

    pub fn stop_compare(&mut self) {
        let Some(w) = self.compare_worker.take() else {
            if self.compare.take().is_none() {
                self.push_log(Level::Info, "not comparing (compare MODEL_ID starts)");
            }
            return;
        };
        let _ = w.tx.try_send(RolloutCmd::Shutdown);
        self.compare = None;
        self.compare_box.take();
        self.send(RolloutCmd::Peer(None));
        self.push_log(Level::Info, "comparison off");
    }

    pub fn pick_env(&mut self, id: &str) {
        match self.registry.env(id) {
            Ok(f) => {
                let f = f.clone();
                self.env_id = Some(f.id.clone());
                self.send_all(RolloutCmd::LoadEnv(f));
            }
            Err(e) => self.push_log(Level::Error, e),
        }
    }

    pub fn pick_model(&mut self, id: &str) {
        match self.registry.model(id) {
            Ok(f) => {
                let f = f.clone();
                self.model_id = Some(f.id.clone());
                // The pane now shows the workbench's own model: `t` trains that one.
                self.core.shown = None;
                self.pane_checkpoint = None;
                self.send(RolloutCmd::LoadModel(f));
                self.resync_compare();
            }
            Err(e) => self.push_log(Level::Error, e),
        }
    }

    fn load_checkpoint(&mut self, p: PathBuf) {
        // The worker reports a file it cannot load; a readable header is remembered for `t`.
        if let Ok((h, _)) = crate::checkpoint::read(&p) {
            self.model_id = Some(h.plugin_id.clone());
            self.core.shown = None;
            self.pane_checkpoint = Some((h.plugin_id, h.config));
        }
        let models: Vec<_> = self.registry.models().cloned().collect();
        self.send(RolloutCmd::LoadCheckpoint(p, models));
        self.resync_compare();
    }

    /// A new model on side A restarts its episode; when comparing, both sides restart on A's
    /// seed (also when the load failed and A kept its episode), so they stay on one seed and step.
    fn resync_compare(&mut self) {
        if self.compare_worker.is_some() {
            self.send_all(RolloutCmd::Reset(Some(self.rollout.seed)));
        }
    }

    fn start_training(&mut self) {
        if let Some(j) = self.shown_job()
            && !j.is_done()
        {
            let p = j.toggle_pause();
            self.push_log(Level::Info, format!("job {} {}", j.id, if p { "paused" } else { "resumed" }));
            return;
        }
        let (Some(env), Some(model)) = (self.env_id.clone(), self.model_id.clone()) else {
            self.push_log(Level::Warn, "pick an env (e) and a model (m) before training");
            return;
        };
        let (Ok(env), Ok(model)) = (self.registry.env(&env).cloned(), self.registry.model(&model).cloned()) else {
            return;
        };
        // A scripted model on show is trained as itself (its config), a checkpoint on the pane as
        // a fresh model of its config; otherwise the preset.
        let from_checkpoint =
            self.core.shown.is_none() && self.pane_checkpoint.as_ref().is_some_and(|(id, _)| *id == model.id);
        let config = self
            .core
            .shown
            .as_ref()
            .filter(|s| s.plugin_id == model.id)
            .map(|s| s.config.clone())
            .or_else(|| self.pane_checkpoint.as_ref().filter(|(id, _)| *id == model.id).map(|(_, c)| c.clone()));
        if from_checkpoint {
            self.push_log(
                Level::Info,
                format!(
                    "t trains a new {} built like the checkpoint on the pane (its config, fresh weights)",
                    model.id
                ),
            );
        }
        if !self.workers {
            return;
        }
        if let Some(config) = &config {
            // The pane takes the job's model (uid 0: the workbench's own), built like the shown one.
            let shown = ShownModel {
                uid: 0,
                plugin_id: model.id.clone(),
                config: config.clone(),
                weights: None,
                normalization: None,
                step: 0,
                env_id: Some(env.id.clone()),
                mask: self.core.mask.as_ref().map(|m| m.label.clone()),
                goal: self.core.goal.as_ref().map(|g| g.label().to_string()),
                label: format!("{} (trained by t)", model.id),
                template: None,
            };
            self.send(RolloutCmd::Show(model.clone(), Box::new(shown)));
        }
        let req = TrainRequest { env, model, config, steps_per_phase: self.train_steps };
        let job = self.core.start_training(req, self.job_log());
        self.push_log(
            Level::Info,
            format!("job {} {} started ({} steps per phase)", job.id, job.name, self.train_steps),
        );
        self.selected_job = Some(job.id);
        self.board_seen = 0;
    }

    /// The ready default `augur tui --demo` opens on: Sawyer reach, the workbench PCDT, and a
    /// job training it on the shipped dataset; the pane follows its weights as they improve.
    /// Loads a pretrained checkpoint onto the panes; `t` then trains a fresh model of the same
    /// plugin and config, which the pane follows.
    pub fn pick_pretrained(&mut self, path: &std::path::Path) {
        match crate::checkpoint::read(path) {
            Ok((h, _)) => {
                self.model_id = Some(h.plugin_id.clone());
                self.load_checkpoint(path.to_path_buf());
            }
            Err(e) => self.push_log(Level::Error, format!("pretrained checkpoint: {e}")),
        }
    }

    pub fn start_demo(&mut self) {
        const ENV: &str = "sawyer-reach-v0";
        if self.registry.find_env(ENV).is_none() || self.registry.find_model("pcdt").is_none() {
            return self
                .push_log(Level::Warn, "demo: the Sawyer env or the PCDT plugin is not built (make build-release)");
        }
        self.pick_env(ENV);
        let shipped =
            pretrained::for_env(&data_paths::search_dirs(), ENV).into_iter().find(|p| p.header.plugin_id == "pcdt");
        if let Some(p) = shipped {
            self.pick_pretrained(&p.path);
            return self.push_log(
                Level::Info,
                format!(
                    "demo: {} on {ENV}; press {} to play, {} to step, t to train a fresh one, : for the REPL",
                    p.label(),
                    self.keymap.hint(Action::PlayPause),
                    self.keymap.hint(Action::Step)
                ),
            );
        }
        self.pick_model("pcdt");
        self.start_training();
        self.push_log(
            Level::Info,
            format!(
                "demo: PCDT trains on {ENV}; press {} to play the rollout, {} to step, : for the REPL",
                self.keymap.hint(Action::PlayPause),
                self.keymap.hint(Action::Step)
            ),
        );
    }

    /// Stops the shown job (else any running one); false when none runs.
    pub fn stop_training(&mut self) -> bool {
        let running = self
            .shown_job()
            .filter(|j| !j.is_done())
            .or_else(|| self.core.board.jobs().into_iter().rev().find(|j| !j.is_done()));
        if let Some(j) = running {
            j.request_cancel();
            self.push_log(Level::Warn, format!("stopping job {} {}", j.id, j.name));
            return true;
        }
        false
    }

    // ------------------------------------------------------------------ input

    pub fn handle_event(&mut self, ev: Event) {
        match ev {
            Event::Key(k) if k.kind != KeyEventKind::Release => self.handle_key(k),
            Event::Mouse(m) if self.mouse => self.handle_mouse(m),
            Event::Resize(..) => self.dirty = true,
            Event::Paste(s) if self.focus == Pane::Repl => self.insert_str(&s),
            _ => {}
        }
    }

    pub fn handle_mouse(&mut self, m: MouseEvent) {
        let at = |r: &Rect| m.column >= r.x && m.column < r.x + r.width && m.row >= r.y && m.row < r.y + r.height;
        let hit = self.rects.iter().find(|(_, r)| at(r)).map(|(p, _)| *p);
        match m.kind {
            MouseEventKind::Down(MouseButton::Left) => {
                if let Some(p) = hit {
                    self.set_focus(p);
                }
                // A click on the picture places the goal there (nothing to place without an env).
                if hit == Some(Pane::Rollout)
                    && self.modal.is_none()
                    && self.rollout.env_id.is_some()
                    && let Some((side, col, row)) = self.rollout_cell_at(m.column, m.row)
                {
                    self.send_to(side, RolloutCmd::PickGoalAt(col, row));
                }
            }
            MouseEventKind::ScrollUp if hit == Some(Pane::Log) => self.log_scroll = self.log_scroll.saturating_add(3),
            MouseEventKind::ScrollDown if hit == Some(Pane::Log) => self.log_scroll = self.log_scroll.saturating_sub(3),
            _ => return,
        }
        self.dirty = true;
    }

    /// The side and picture cell (column, row within the env's text) under a screen position,
    /// as the last frame laid the rollout pane out; None off the pictures.
    pub fn rollout_cell_at(&self, col: u16, row: u16) -> Option<(Side, u16, u16)> {
        let (_, pane) = self.rects.iter().find(|(p, _)| *p == Pane::Rollout)?;
        let sides = self.sides();
        let areas = layout::rollout_text_areas(*pane, sides.len());
        sides.iter().zip(areas).find_map(|((side, _), a)| {
            let inside = col >= a.x && col < a.x + a.width && row >= a.y && row < a.y + a.height;
            inside.then(|| (*side, col - a.x, row - a.y))
        })
    }

    fn set_focus(&mut self, p: Pane) {
        if p != self.focus {
            self.last_focus = self.focus;
            self.focus = p;
        }
    }

    pub fn handle_key(&mut self, k: KeyEvent) {
        self.dirty = true;
        if let Some(m) = self.modal.take() {
            self.modal = self.modal_key(m, k);
            return;
        }
        let action = self.keymap.action(&k);
        if action == Some(Action::Interrupt) {
            return self.interrupt();
        }
        if self.focus == Pane::Repl {
            return self.repl_key(k);
        }
        if let Some(a) = action {
            self.act(a);
        }
    }

    fn interrupt(&mut self) {
        if let Some(s) = &self.script
            && s.is_busy()
        {
            s.cancel.store(true, Ordering::SeqCst);
            self.push_log(Level::Warn, "interrupting the script");
        } else if self.stop_training() {
        } else if self.rollout.playing || self.compare.as_ref().is_some_and(|b| b.playing) {
            self.send_all(RolloutCmd::Play(false));
        } else {
            self.push_log(Level::Info, "nothing to interrupt (q quits)");
        }
    }

    pub fn act(&mut self, a: Action) {
        match a {
            Action::Quit => {
                if self.training_active() || self.script_busy() {
                    let what = if self.training_active() { "a training job is running" } else { "a script is running" };
                    self.modal = Some(Modal::ConfirmQuit(what.into()));
                } else {
                    self.quit = true;
                }
            }
            Action::Interrupt => self.interrupt(),
            Action::Help => self.modal = Some(Modal::Help),
            Action::FocusNext | Action::FocusPrev => {
                let i = Pane::ALL.iter().position(|p| *p == self.focus).unwrap_or(0);
                let n = Pane::ALL.len();
                let j = if a == Action::FocusNext { (i + 1) % n } else { (i + n - 1) % n };
                self.set_focus(Pane::ALL[j]);
            }
            Action::Zoom => self.zoomed = !self.zoomed,
            Action::RotateLayout => self.layout = (self.layout + 1) % layout::LAYOUTS,
            Action::FocusRepl => self.set_focus(Pane::Repl),
            Action::PickEnv => {
                let items: Vec<_> = self.registry.envs().map(|f| (f.id.clone(), f.description.clone())).collect();
                let selected = self.env_id.as_ref().and_then(|id| items.iter().position(|(i, _)| i == id)).unwrap_or(0);
                self.modal = Some(Modal::Picker { kind: PickKind::Env, items, selected });
            }
            Action::PickModel => {
                let mut items: Vec<_> = self.registry.models().map(|f| (f.id.clone(), f.description.clone())).collect();
                self.picker_checkpoints.clear();
                if let Some(env) = self.env_id.clone().or_else(|| self.rollout.env_id.clone()) {
                    for p in pretrained::for_env(&data_paths::search_dirs(), &env) {
                        if self.registry.find_model(&p.header.plugin_id).is_some() {
                            items.push((p.label(), p.description()));
                            self.picker_checkpoints.push((p.label(), p.path));
                        }
                    }
                }
                let selected =
                    self.model_id.as_ref().and_then(|id| items.iter().position(|(i, _)| i == id)).unwrap_or(0);
                self.modal = Some(Modal::Picker { kind: PickKind::Model, items, selected });
            }
            Action::LoadCheckpoint => {
                self.modal = Some(Modal::Prompt {
                    title: "load checkpoint".into(),
                    input: String::new(),
                    purpose: PromptPurpose::LoadCheckpoint,
                })
            }
            Action::SaveCheckpoint => {
                self.modal = Some(Modal::Prompt {
                    title: "save checkpoint to".into(),
                    input: "model.augur".into(),
                    purpose: PromptPurpose::SaveCheckpoint,
                })
            }
            Action::Train => self.start_training(),
            Action::StopTrain => {
                if !self.stop_training() {
                    self.push_log(Level::Info, "no training job is running");
                }
            }
            Action::Compare => {
                if self.comparing() {
                    self.stop_compare();
                } else if self.rollout.env_id.is_none() && self.env_id.is_none() {
                    self.push_log(Level::Warn, "compare: load an env (e) and a model (m) first");
                } else {
                    let items: Vec<_> = self.registry.models().map(|f| (f.id.clone(), f.description.clone())).collect();
                    self.modal = Some(Modal::Picker { kind: PickKind::Compare, items, selected: 0 });
                }
            }
            Action::Step => self.send_all(RolloutCmd::Step(1)),
            Action::PlayPause => self.play_pause(),
            Action::Faster => self.send_all(RolloutCmd::Speed(self.rollout.speed * 2.0)),
            Action::Slower => self.send_all(RolloutCmd::Speed(self.rollout.speed / 2.0)),
            Action::StepBack => self.send_all(RolloutCmd::StepBack),
            Action::Reset => self.send_all(RolloutCmd::Reset(None)),
            Action::CursorLeft => self.cursor([-1, 0, 0]),
            Action::CursorRight => self.cursor([1, 0, 0]),
            Action::CursorUp => self.cursor([0, 1, 0]),
            Action::CursorDown => self.cursor([0, -1, 0]),
            Action::CursorRaise => self.cursor([0, 0, 1]),
            Action::CursorLower => self.cursor([0, 0, -1]),
            Action::SetGoal => self.send_all(RolloutCmd::SetGoal(None)),
            Action::ScrollUp => self.log_scroll = self.log_scroll.saturating_add(5),
            Action::ScrollDown => self.log_scroll = self.log_scroll.saturating_sub(5),
        }
    }

    fn cursor(&mut self, d: [i32; 3]) {
        match self.focus {
            Pane::Log => {
                self.log_scroll = if d[1] > 0 {
                    self.log_scroll.saturating_add(1)
                } else if d[1] < 0 {
                    self.log_scroll.saturating_sub(1)
                } else {
                    self.log_scroll
                };
            }
            _ => self.send_all(RolloutCmd::MoveCursor(d)),
        }
    }

    fn modal_key(&mut self, m: Modal, k: KeyEvent) -> Option<Modal> {
        match m {
            Modal::Help | Modal::Mask { .. } => None,
            Modal::ConfirmQuit(w) => match k.code {
                KeyCode::Char('y') | KeyCode::Char('Y') | KeyCode::Enter => {
                    self.stop_training();
                    if let Some(s) = &self.script {
                        s.cancel.store(true, Ordering::SeqCst);
                    }
                    self.quit = true;
                    None
                }
                KeyCode::Char('n') | KeyCode::Esc => None,
                _ => Some(Modal::ConfirmQuit(w)),
            },
            Modal::Picker { kind, items, mut selected } => {
                match k.code {
                    KeyCode::Esc | KeyCode::Char('q') => return None,
                    KeyCode::Up | KeyCode::Char('k') => selected = selected.saturating_sub(1),
                    KeyCode::Down | KeyCode::Char('j') => selected = (selected + 1).min(items.len().saturating_sub(1)),
                    KeyCode::Home => selected = 0,
                    KeyCode::End => selected = items.len().saturating_sub(1),
                    KeyCode::Enter => {
                        if let Some((id, _)) = items.get(selected) {
                            let id = id.clone();
                            match kind {
                                PickKind::Env => self.pick_env(&id),
                                PickKind::Model => match self.picker_checkpoints.iter().find(|(l, _)| *l == id) {
                                    Some((_, path)) => {
                                        let path = path.clone();
                                        self.pick_pretrained(&path);
                                    }
                                    None => self.pick_model(&id),
                                },
                                PickKind::Compare => self.start_compare(&id),
                            }
                        }
                        return None;
                    }
                    KeyCode::Char(c) if c.is_alphanumeric() => {
                        if let Some(i) = items
                            .iter()
                            .enumerate()
                            .skip(selected + 1)
                            .chain(items.iter().enumerate())
                            .find(|(_, (id, _))| id.starts_with(c))
                            .map(|(i, _)| i)
                        {
                            selected = i;
                        }
                    }
                    _ => {}
                }
                Some(Modal::Picker { kind, items, selected })
            }
            Modal::Prompt { title, mut input, purpose } => {
                match k.code {
                    KeyCode::Esc => return None,
                    KeyCode::Enter => {
                        let p = PathBuf::from(input.trim());
                        match purpose {
                            PromptPurpose::LoadCheckpoint => self.load_checkpoint(p),
                            PromptPurpose::SaveCheckpoint => self.send(RolloutCmd::SaveCheckpoint(p)),
                        }
                        return None;
                    }
                    KeyCode::Backspace => {
                        input.pop();
                    }
                    KeyCode::Char(c) if !k.modifiers.contains(KeyModifiers::CONTROL) => input.push(c),
                    _ => {}
                }
                Some(Modal::Prompt { title, input, purpose })
            }
        }
    }

    fn insert_str(&mut self, s: &str) {
        self.repl.editor.insert_str(s.replace("\r\n", "\n").replace('\r', ""));
    }

    fn newline(&mut self) {
        self.repl.editor.insert_newline();
    }

    fn needs_more(src: &str) -> bool {
        let mut depth = 0i32;
        let mut in_str = false;
        let mut prev = ' ';
        for c in src.chars() {
            match c {
                '"' if prev != '\\' => in_str = !in_str,
                '(' | '[' | '{' if !in_str => depth += 1,
                ')' | ']' | '}' if !in_str => depth -= 1,
                _ => {}
            }
            prev = c;
        }
        depth > 0 || src.trim_end().ends_with('\\')
    }

    /// REPL keys: submission, history, completion and the pane's own keys here; editing
    /// (cursor moves, word moves, selection, undo/redo, kill and yank) goes to the editor widget.
    fn repl_key(&mut self, k: KeyEvent) {
        let ctrl = k.modifiers.contains(KeyModifiers::CONTROL);
        let alt = k.modifiers.contains(KeyModifiers::ALT);
        let (row, _) = self.repl.cursor();
        let last_row = self.repl.lines().len() - 1;
        let r = &mut self.repl;
        match k.code {
            KeyCode::Esc => {
                self.focus = if self.last_focus == Pane::Repl { Pane::Rollout } else { self.last_focus };
                self.repl.completions.clear();
            }
            KeyCode::Enter if alt || k.modifiers.contains(KeyModifiers::SHIFT) => self.newline(),
            KeyCode::Char('j') if ctrl => self.newline(),
            KeyCode::Enter => {
                let src = r.text();
                if Self::needs_more(&src) {
                    return self.newline();
                }
                self.submit(src);
            }
            KeyCode::Tab => {
                let w = r.word_before_cursor();
                if let Some(s) = &self.script {
                    let _ = s.tx.try_send(ScriptReq::Complete(w));
                }
            }
            KeyCode::Up if row == 0 && !ctrl && !alt => {
                if r.history.is_empty() {
                    return;
                }
                let p = r.hist_pos.map(|p| p.saturating_sub(1)).unwrap_or(r.history.len() - 1);
                r.hist_pos = Some(p);
                let h = r.history[p].clone();
                r.set_text(&h);
            }
            KeyCode::Down if row == last_row && !ctrl && !alt => {
                if let Some(p) = r.hist_pos {
                    if p + 1 < r.history.len() {
                        r.hist_pos = Some(p + 1);
                        let h = r.history[p + 1].clone();
                        r.set_text(&h);
                    } else {
                        r.hist_pos = None;
                        r.set_text("");
                    }
                }
            }
            // Ctrl-U clears to the line start, as in a shell; undo is Ctrl-Z here (the widget's
            // own undo key is Ctrl-U), redo the widget's Ctrl-R.
            KeyCode::Char('u') if ctrl => {
                r.editor.delete_line_by_head();
            }
            KeyCode::Char('z') if ctrl => {
                r.editor.undo();
            }
            KeyCode::Char('l') if ctrl => r.output.clear(),
            KeyCode::PageUp => self.log_scroll = self.log_scroll.saturating_add(5),
            KeyCode::PageDown => self.log_scroll = self.log_scroll.saturating_sub(5),
            _ => {
                r.editor.input(k);
            }
        }
    }

    fn submit(&mut self, src: String) {
        let r = &mut self.repl;
        r.completions.clear();
        r.hist_pos = None;
        r.set_text("");
        if src.trim().is_empty() {
            return;
        }
        for (i, l) in src.lines().enumerate() {
            r.output.push((ReplKind::Input, format!("{} {l}", if i == 0 { ">" } else { "." })));
        }
        if r.history.last() != Some(&src) {
            r.history.push(src.clone());
            if let Some(p) = &r.history_path {
                if let Some(d) = p.parent() {
                    let _ = std::fs::create_dir_all(d);
                }
                use std::io::Write;
                if let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(p) {
                    let _ = writeln!(f, "{}", src.replace('\n', "\\n"));
                }
            }
        }
        let id = r.next_id;
        r.next_id += 1;
        match &self.script {
            Some(s) => {
                if s.tx.try_send(ScriptReq::Eval(id, src)).is_err() {
                    self.push_log(Level::Warn, "the script engine is busy (Ctrl-C interrupts)");
                }
            }
            None => self.repl.output.push((ReplKind::Error, "no script engine".into())),
        }
    }

    // ------------------------------------------------------------------ view

    /// Tells each rollout worker the size of its picture (half the pane each when comparing).
    pub(super) fn send_render_sizes(&mut self) {
        let Some((_, r)) = self.rects.iter().find(|(p, _)| *p == Pane::Rollout).copied() else { return };
        let areas = layout::rollout_text_areas(r, self.sides().len());
        if let Some(a) = areas.first()
            && (a.width, a.height) != self.sent_size
            && self.rollout_worker.is_some()
        {
            self.sent_size = (a.width, a.height);
            self.send_to(Side::A, RolloutCmd::Resize(a.width, a.height));
        }
        if let Some(b) = areas.get(1)
            && (b.width, b.height) != self.sent_size_b
            && self.compare_worker.is_some()
        {
            self.sent_size_b = (b.width, b.height);
            self.send_to(Side::B, RolloutCmd::Resize(b.width, b.height));
        }
    }

    pub fn shutdown(&mut self) {
        self.stop_training();
        if let Some(w) = self.rollout_worker.take() {
            let _ = w.tx.try_send(RolloutCmd::Shutdown);
        }
        if let Some(w) = self.compare_worker.take() {
            let _ = w.tx.try_send(RolloutCmd::Shutdown);
        }
        if let Some(s) = &self.script {
            s.cancel.store(true, Ordering::SeqCst);
        }
        // Jobs stop at their next step (writing last.augur); wait a little for them.
        let jobs = self.core.board.jobs();
        for j in &jobs {
            j.request_cancel();
        }
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(1);
        while jobs.iter().any(|j| !j.is_done()) && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
}

impl Drop for App {
    fn drop(&mut self) {
        self.shutdown();
    }
}
