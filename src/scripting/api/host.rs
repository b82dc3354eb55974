//! One session's host state: the registry, folders, output sinks, jobs and goal servers every API function shares.

use super::record::Record;
use crate::core::WorkbenchCmd;
use crate::core::command::GoalFnFactory;
use crate::core::jobs::{JobBoard, ProgressFn};
use crate::data::sampler::GoalIndexFn;
use crate::plugin_host::{EnvInstance, Registry};
use crate::runs::RunDir;
use crate::runs::progress::Progress;
use crate::scripting::convert::*;
use crate::scripting::goals::{Caller, GoalCall, GoalServer, RemoteGoal};
use crate::scripting::{OutputKind, OutputSink};
use augur_plugin::spec::EnvSpec;
use rhai::EvalAltResult;
use rhai::FnPtr;
use serde_json::json;
use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};

/// One row of the end-of-session summary.
#[derive(Clone, Debug)]
pub struct RunRow {
    pub kind: String,
    pub dir: PathBuf,
    pub model: String,
    pub detail: String,
    pub wall_s: f64,
}

/// A finished job's result as the script sees it.
pub struct Reaped {
    pub result: Result<Record, String>,
    /// A goal function's own error, position intact (returned once).
    pub goal_error: Option<Box<EvalAltResult>>,
}

pub(crate) struct Host {
    pub registry: Registry,
    pub runs_root: PathBuf,
    /// Folders searched for shipped datasets, in order ([`crate::core::data_paths`]).
    pub datasets_dirs: Vec<PathBuf>,
    pub out: OutputSink,
    pub progress: ProgressFn,
    /// Where this session's jobs go (the workbench's board in the TUI).
    pub jobs: Arc<JobBoard>,
    /// Jobs' questions to scripted goal samplers, answered on this thread ([`Host::pump`]).
    pub goal_tx: SyncSender<GoalCall>,
    pub goal_rx: Receiver<GoalCall>,
    pub goal_servers: RefCell<HashMap<u64, GoalServer>>,
    /// Ids of models (their uid) and goal servers.
    pub next_id: Cell<u64>,
    pub wake: Option<Arc<dyn Fn() + Send + Sync>>,
    pub panes: Option<Arc<dyn Fn(WorkbenchCmd) + Send + Sync>>,
    /// Finished jobs' results, by job id (what `wait` and `.result` return).
    pub reaped: RefCell<HashMap<u64, Reaped>>,
    /// The k of the model last shown, for scripted masks shown after it.
    pub shown_k: Cell<Option<usize>>,
    /// The uid of the script model last shown on the panes: its rollouts are mirrored there.
    pub shown_model: Cell<Option<u64>>,
    pub cancel: Arc<AtomicBool>,
    /// (file name, source) of the script being run, copied into run directories.
    pub script: RefCell<Option<(String, String)>>,
    pub runs: RefCell<Vec<RunRow>>,
    pub mask_pool: usize,
    pub specs: RefCell<HashMap<String, EnvSpec>>,
}

impl Host {
    pub fn say(&self, s: &str) {
        (self.out)(OutputKind::Print, s)
    }

    pub(crate) fn report(&self, quiet: bool, p: &Progress) {
        if !quiet {
            (self.progress.lock().unwrap_or_else(|e| e.into_inner()))(p)
        }
    }

    pub fn new_id(&self) -> u64 {
        let id = self.next_id.get();
        self.next_id.set(id + 1);
        id
    }

    /// Answers jobs' goal questions: waits up to `wait` for the first, then takes all pending.
    pub fn pump(&self, caller: &Caller, wait: std::time::Duration) {
        let mut next = if wait.is_zero() { self.goal_rx.try_recv().ok() } else { self.goal_rx.recv_timeout(wait).ok() };
        while let Some(call) = next {
            // Out of the map while it runs: a goal function may call back into the API.
            let server = self.goal_servers.borrow_mut().remove(&call.server);
            let answer = match server {
                Some(mut s) => {
                    let a = s.answer(caller, &call.ds, call.episode, call.t, call.len);
                    self.goal_servers.borrow_mut().insert(call.server, s);
                    a
                }
                None => Err("the goal function of this job is gone".to_string()),
            };
            let _ = call.reply.send(answer);
            next = self.goal_rx.try_recv().ok();
        }
    }

    /// A goal server for a scripted goal sampler; jobs reach it through the returned factory.
    pub fn goal_server(&self, f: FnPtr, seed: u64) -> (u64, GoalFnFactory) {
        let id = self.new_id();
        self.goal_servers.borrow_mut().insert(id, GoalServer::new(f, seed));
        let tx = self.goal_tx.clone();
        let wake = self.wake.clone();
        let build: GoalFnFactory = Arc::new(move |ds, cancel| {
            Box::new(RemoteGoal { server: id, ds, tx: tx.clone(), wake: wake.clone(), cancel })
                as Box<dyn GoalIndexFn + Send>
        });
        (id, build)
    }

    pub(crate) fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    pub(crate) fn spec_of(&self, env_id: &str) -> Result<EnvSpec, String> {
        if let Some(s) = self.specs.borrow().get(env_id) {
            return Ok(s.clone());
        }
        let f = self.registry.env(env_id)?;
        let inst = EnvInstance::create(f, &json!({})).map_err(|e| e.to_string())?;
        let spec = inst.spec().clone();
        self.specs.borrow_mut().insert(env_id.into(), spec.clone());
        Ok(spec)
    }

    pub(crate) fn open_run(&self, name: &str) -> RR<RunDir> {
        let run = RunDir::create(&self.runs_root, name)
            .map_err(|e| format!("cannot create a run directory in {}: {e}", self.runs_root.display()))?;
        if let Some((file, src)) = &*self.script.borrow() {
            let file = Path::new(file)
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| "script.rhai".into());
            let file = if file.ends_with(".rhai") { file } else { format!("{file}.rhai") };
            run.copy_script(&file, src).map_err(|e| e.to_string())?;
        }
        Ok(run)
    }
}
