//! The REPL's engine runs on its own thread behind [`ScriptBackend`]. The shipped backend is
//! the scripting engine ([`crate::scripting::Session`] when it is built in); tests use fakes.
//! Workbench commands a script asks for (load an env, step, ...) come back to the UI as
//! [`WorkbenchCmd`]s through a [`Workbench`] handle, so scripts and keys share one code path.

use crate::core::JobBoard;
pub use crate::core::WorkbenchCmd;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// An error with its position, for the caret under the input.
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptFailure {
    pub line: usize,
    pub column: usize,
    pub message: String,
    pub snippet: String,
}

/// Something that evaluates REPL input. Lives on the script thread only (need not be `Send`).
pub trait ScriptBackend {
    /// Evaluates one submission; returns the pretty-printed value ("" for unit).
    fn eval(&mut self, src: &str) -> Result<String, ScriptFailure>;
    /// Names that complete `prefix` (API functions, variables, fields after a dot).
    fn completions(&mut self, prefix: &str) -> Vec<String>;
    /// A one-word description for the status bar.
    fn name(&self) -> String;
    /// Answers what background jobs ask of the engine (scripted goal samplers); called when
    /// woken and after every evaluation.
    fn service(&mut self) {}
}

/// A cloneable handle scripts use to reach the workbench.
#[derive(Clone)]
pub struct Workbench {
    tx: SyncSender<ScriptEvent>,
}

impl Workbench {
    pub fn send(&self, c: WorkbenchCmd) {
        let _ = self.tx.send(ScriptEvent::Workbench(c));
    }
}

/// Where `print` output goes (the script thread blocks when the UI is far behind).
#[derive(Clone)]
pub struct PrintSink {
    tx: SyncSender<ScriptEvent>,
}

impl PrintSink {
    pub fn print(&self, s: &str) {
        let _ = self.tx.send(ScriptEvent::Print(s.to_string()));
    }
}

#[derive(Clone, Debug)]
pub enum ScriptEvent {
    Started(u64),
    Value(u64, String),
    Error(u64, ScriptFailure),
    Print(String),
    Completions(String, Vec<String>),
    Workbench(WorkbenchCmd),
    Ready(String),
}

pub enum ScriptReq {
    Eval(u64, String),
    Complete(String),
    /// A background job waits for the engine (see [`ScriptBackend::service`]).
    Wake,
}

/// Everything a backend constructor gets on the script thread.
pub struct BackendCtx {
    pub print: PrintSink,
    pub cancel: Arc<AtomicBool>,
    pub workbench: Workbench,
    /// The workbench's jobs: a script's `start` puts its jobs here, where the panes see them.
    pub jobs: Arc<JobBoard>,
    /// Wakes the script thread to [`ScriptBackend::service`] a job (never blocks).
    pub wake: Arc<dyn Fn() + Send + Sync>,
}

pub type BackendFactory = Box<dyn FnOnce(BackendCtx) -> Box<dyn ScriptBackend> + Send>;

pub struct ScriptWorker {
    pub tx: SyncSender<ScriptReq>,
    pub rx: Receiver<ScriptEvent>,
    pub cancel: Arc<AtomicBool>,
    pub busy: Arc<Mutex<Option<u64>>>,
    pub handle: Option<JoinHandle<()>>,
}

impl ScriptWorker {
    pub fn spawn(make: BackendFactory, jobs: Arc<JobBoard>) -> Self {
        let (tx, req_rx) = sync_channel::<ScriptReq>(16);
        let waker = tx.clone();
        let wake: Arc<dyn Fn() + Send + Sync> = Arc::new(move || {
            // A full queue wakes the thread anyway: every request is followed by a service.
            let _ = waker.try_send(ScriptReq::Wake);
        });
        let (ev_tx, rx) = sync_channel::<ScriptEvent>(1024);
        let cancel = Arc::new(AtomicBool::new(false));
        let busy = Arc::new(Mutex::new(None));
        let (c2, b2) = (cancel.clone(), busy.clone());
        let handle = std::thread::Builder::new()
            .name("augur-script".into())
            .spawn(move || {
                let ctx = BackendCtx {
                    print: PrintSink { tx: ev_tx.clone() },
                    cancel: c2.clone(),
                    workbench: Workbench { tx: ev_tx.clone() },
                    jobs,
                    wake,
                };
                let mut backend = make(ctx);
                let _ = ev_tx.send(ScriptEvent::Ready(backend.name()));
                while let Ok(req) = req_rx.recv() {
                    match req {
                        ScriptReq::Eval(id, src) => {
                            c2.store(false, Ordering::SeqCst);
                            *b2.lock().unwrap() = Some(id);
                            let _ = ev_tx.send(ScriptEvent::Started(id));
                            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| backend.eval(&src)));
                            *b2.lock().unwrap() = None;
                            let ev = match r {
                                Ok(Ok(v)) => ScriptEvent::Value(id, v),
                                Ok(Err(e)) => ScriptEvent::Error(id, e),
                                Err(_) => ScriptEvent::Error(
                                    id,
                                    ScriptFailure {
                                        line: 1,
                                        column: 1,
                                        message: "the script engine panicked".into(),
                                        snippet: String::new(),
                                    },
                                ),
                            };
                            let _ = ev_tx.send(ev);
                        }
                        ScriptReq::Complete(prefix) => {
                            let c = backend.completions(&prefix);
                            let _ = ev_tx.send(ScriptEvent::Completions(prefix, c));
                        }
                        ScriptReq::Wake => {}
                    }
                    backend.service();
                }
            })
            .expect("spawn the script worker");
        Self { tx, rx, cancel, busy, handle: Some(handle) }
    }

    pub fn is_busy(&self) -> bool {
        self.busy.lock().map(|b| b.is_some()).unwrap_or(false)
    }
}

/// The workbench's own command words, understood by every backend before the script engine
/// sees the input: `env ID`, `model ID`, `step [N]`, `reset [SEED]`, `play`, `pause`,
/// `goal X Y [Z]`, `train [STEPS]`, `load FILE`, `compare MODEL|FILE`, `compare off`.
pub fn parse_command(src: &str) -> Option<Result<WorkbenchCmd, String>> {
    // Anything that looks like script syntax goes to the engine (file names may have dots).
    let takes_path = ["goal ", "load ", "compare "].iter().any(|p| src.starts_with(p));
    if src.contains(['(', ')', '"', '=', ';', '{', '[', '.']) && !takes_path {
        return None;
    }
    let mut w = src.split_whitespace();
    let head = w.next()?;
    let rest: Vec<&str> = w.collect();
    let num = |i: usize| rest.get(i).map(|s| s.parse::<f64>().map_err(|_| format!("'{s}' is not a number")));
    let r = match head {
        "env" => rest.first().map(|s| WorkbenchCmd::Env(s.to_string())).ok_or_else(|| "usage: env ID".to_string()),
        "model" => {
            rest.first().map(|s| WorkbenchCmd::Model(s.to_string())).ok_or_else(|| "usage: model ID".to_string())
        }
        "step" => num(0).transpose().map(|n| WorkbenchCmd::Step(n.unwrap_or(1.0).max(1.0) as u32)),
        "reset" => num(0).transpose().map(|n| WorkbenchCmd::Reset(n.map(|x| x as u64))),
        "play" => Ok(WorkbenchCmd::Play(true)),
        "pause" => Ok(WorkbenchCmd::Play(false)),
        "goal" => rest
            .iter()
            .map(|s| s.parse::<f32>().map_err(|_| format!("'{s}' is not a number")))
            .collect::<Result<Vec<_>, _>>()
            .map(WorkbenchCmd::Goal),
        "train" => num(0).transpose().map(|n| WorkbenchCmd::Train(n.unwrap_or(200.0) as u64)),
        "load" => {
            rest.first().map(|s| WorkbenchCmd::Checkpoint(s.to_string())).ok_or_else(|| "usage: load FILE".to_string())
        }
        "compare" => match rest.as_slice() {
            ["off"] => Ok(WorkbenchCmd::CompareOff),
            [what] => Ok(WorkbenchCmd::Compare(what.to_string())),
            _ => Err("usage: compare MODEL_ID | compare CHECKPOINT_FILE | compare off".to_string()),
        },
        _ => return None,
    };
    Some(r)
}

pub const COMMAND_WORDS: [&str; 10] =
    ["env", "model", "step", "reset", "play", "pause", "goal", "train", "load", "compare"];

/// A backend with only the workbench commands (used when no script engine is built in, and
/// as the front of every backend).
pub struct CommandBackend<B> {
    pub inner: Option<B>,
    pub workbench: Workbench,
    /// Env and model ids: a bare id does what the input hint says (`pcdt` = `model pcdt`).
    pub env_ids: Vec<String>,
    pub model_ids: Vec<String>,
}

impl<B> CommandBackend<B> {
    /// A bare env or model id as the command it names.
    fn bare_id(&self, src: &str) -> Option<WorkbenchCmd> {
        let id = src.trim();
        if self.model_ids.iter().any(|m| m == id) {
            Some(WorkbenchCmd::Model(id.to_string()))
        } else if self.env_ids.iter().any(|e| e == id) {
            Some(WorkbenchCmd::Env(id.to_string()))
        } else {
            None
        }
    }
}

impl<B: ScriptBackend> ScriptBackend for CommandBackend<B> {
    fn service(&mut self) {
        if let Some(b) = self.inner.as_mut() {
            b.service();
        }
    }

    fn eval(&mut self, src: &str) -> Result<String, ScriptFailure> {
        if let Some(c) = self.bare_id(src) {
            let s = format!("{c:?}");
            self.workbench.send(c);
            return Ok(format!("ok: {s}"));
        }
        match parse_command(src.trim()) {
            Some(Ok(c)) => {
                let s = format!("{c:?}");
                self.workbench.send(c);
                Ok(format!("ok: {s}"))
            }
            Some(Err(message)) => {
                Err(ScriptFailure { line: 1, column: 1, message, snippet: src.lines().next().unwrap_or("").into() })
            }
            None => match self.inner.as_mut() {
                Some(b) => b.eval(src),
                None => Err(ScriptFailure {
                    line: 1,
                    column: 1,
                    message: format!(
                        "unknown command (the script engine is not built in); commands: {}",
                        COMMAND_WORDS.join(", ")
                    ),
                    snippet: src.lines().next().unwrap_or("").into(),
                }),
            },
        }
    }

    fn completions(&mut self, prefix: &str) -> Vec<String> {
        let mut v: Vec<String> = COMMAND_WORDS
            .iter()
            .filter(|w| w.starts_with(prefix) && !prefix.is_empty())
            .map(|s| s.to_string())
            .collect();
        if let Some(b) = self.inner.as_mut() {
            v.extend(b.completions(prefix));
        }
        v.sort();
        v.dedup();
        v
    }

    fn name(&self) -> String {
        self.inner.as_ref().map(|b| b.name()).unwrap_or_else(|| "commands".into())
    }
}

/// A placeholder for "no engine".
pub struct NoEngine;

impl ScriptBackend for NoEngine {
    fn eval(&mut self, _src: &str) -> Result<String, ScriptFailure> {
        unreachable!("CommandBackend handles input when there is no engine")
    }
    fn completions(&mut self, _prefix: &str) -> Vec<String> {
        vec![]
    }
    fn name(&self) -> String {
        "commands".into()
    }
}

/// The rhai scripting engine ([`crate::scripting::Session`]) as a REPL backend.
pub struct RhaiBackend {
    pub session: crate::scripting::Session,
}

impl ScriptBackend for RhaiBackend {
    fn service(&mut self) {
        self.session.service_jobs();
    }

    fn eval(&mut self, src: &str) -> Result<String, ScriptFailure> {
        match self.session.eval_line(src) {
            Ok(v) if v.is_unit() => Ok(String::new()),
            Ok(v) if v.is_string() => Ok(format!("{v:?}")),
            Ok(v) => Ok(self.session.display(&v)),
            Err(e) => Err(ScriptFailure {
                line: e.line.unwrap_or(1),
                column: e.column.unwrap_or(1),
                message: e.message.clone(),
                snippet: e.snippet.clone().unwrap_or_default(),
            }),
        }
    }
    fn completions(&mut self, prefix: &str) -> Vec<String> {
        self.session.completions(prefix)
    }
    fn name(&self) -> String {
        "rhai".into()
    }
}

/// The backend the app ships with: the workbench commands in front of the rhai session
/// (plugins: discovery plus `plugins`). Prints go to the REPL and the log; progress lines are
/// dropped (the Training pane shows every job); `show(...)` reaches the panes; jobs go on the
/// workbench's board.
pub fn default_backend_with(plugins: Vec<std::path::PathBuf>, runs_dir: std::path::PathBuf) -> BackendFactory {
    Box::new(move |ctx: BackendCtx| {
        let print = ctx.print.clone();
        let panes = ctx.workbench.clone();
        let opts = crate::scripting::SessionOptions {
            plugins,
            runs_dir,
            output: Arc::new(move |_kind, s: &str| print.print(s)),
            progress: Some(Arc::new(|_p: &crate::runs::progress::Progress| {})),
            cancel: ctx.cancel.clone(),
            jobs: Some(ctx.jobs.clone()),
            wake: Some(ctx.wake.clone()),
            panes: Some(Arc::new(move |c| panes.send(c))),
            ..Default::default()
        };
        match crate::scripting::Session::new(opts) {
            Ok(session) => {
                let env_ids = session.registry().envs().map(|f| f.id.clone()).collect();
                let model_ids = session.registry().models().map(|f| f.id.clone()).collect();
                Box::new(CommandBackend {
                    inner: Some(RhaiBackend { session }),
                    workbench: ctx.workbench,
                    env_ids,
                    model_ids,
                }) as Box<dyn ScriptBackend>
            }
            Err(e) => {
                ctx.print.print(&format!("the script engine failed to start: {e}; workbench commands only"));
                Box::new(CommandBackend::<NoEngine> {
                    inner: None,
                    workbench: ctx.workbench,
                    env_ids: vec![],
                    model_ids: vec![],
                })
            }
        }
    })
}

pub fn default_backend() -> BackendFactory {
    default_backend_with(vec![], std::path::PathBuf::from(crate::runs::DEFAULT_ROOT))
}

/// Only the workbench commands (no engine), for tests and benchmarks.
pub fn commands_only() -> BackendFactory {
    Box::new(|ctx: BackendCtx| {
        Box::new(CommandBackend::<NoEngine> {
            inner: None,
            workbench: ctx.workbench,
            env_ids: vec![],
            model_ids: vec![],
        }) as Box<dyn ScriptBackend>
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_takes_a_model_id_a_checkpoint_path_or_off() {
        assert_eq!(parse_command("compare dt-goal"), Some(Ok(WorkbenchCmd::Compare("dt-goal".into()))));
        assert_eq!(
            parse_command("compare runs/a/model.augur"),
            Some(Ok(WorkbenchCmd::Compare("runs/a/model.augur".into())))
        );
        assert_eq!(parse_command("compare off"), Some(Ok(WorkbenchCmd::CompareOff)));
        assert!(matches!(parse_command("compare"), Some(Err(e)) if e.starts_with("usage: compare")));
        assert!(matches!(parse_command("compare a b"), Some(Err(_))));
        // Script syntax still goes to the engine.
        assert_eq!(parse_command("let compare = 1;"), None);
    }
}
