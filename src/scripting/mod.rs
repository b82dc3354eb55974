//! rhai scripting: a sandboxed [`Session`] with augur's typed API (envs, datasets, models,
//! masks, goals, training, evaluation, rollouts, sweeps).
//!
//! # Using a session (headless runner, TUI script worker)
//!
//! ```ignore
//! use augur::scripting::{Session, SessionOptions};
//! let opts = SessionOptions::default(); // stdout sink, stderr progress, ./runs, ./datasets
//! let cancel = opts.cancel.clone();     // keep this on the UI thread: store(true) interrupts
//! let mut s = Session::new(opts).unwrap();
//! s.run_file("scripts/tutorial.rhai".as_ref()).unwrap_or_else(|e| eprintln!("{e}"));
//! let v = s.eval_line("let x = 40 + 2; x").unwrap();   // REPL: variables and fns persist
//! assert_eq!(v.as_int().unwrap(), 42);
//! let _names = s.completions("mask_");                  // tab completion (also "var.field")
//! ```
//!
//! - **Threads.** A `Session` (its rhai `Engine`) is not `Send`: create it on the thread that
//!   runs scripts (one engine per thread). Everything passed in through [`SessionOptions`]
//!   (output sink, progress sink, cancel flag) is `Send + Sync`, so the UI thread can keep
//!   clones.
//! - **Output.** `print`/`debug` and the API's own messages go to [`SessionOptions::output`]
//!   (stdout by default); progress of training/evaluation to [`SessionOptions::progress`]
//!   (a redrawn stderr line by default).
//! - **Cancel.** Setting the flag stops the running script within one rhai operation, and long
//!   native actions (train, evaluate, rollout.run) between steps; each `eval_line`/`run_file`
//!   clears it first.
//! - **Errors.** [`ScriptError`] carries `source_name`, `line`, `column`, `message` and the
//!   offending line; its `Display` is `file:line:col: message` plus the line and a caret.
//! - **Sandbox.** Operation limit ([`SessionOptions::max_operations`] per evaluation), call depth
//!   64, expression depth 64, strings ≤ 1 MiB, arrays ≤ 1M elements, maps ≤ 100k entries,
//!   `eval` disabled, strict variables, no modules / imports.
//! - **Script callbacks.** Mask closures fill a pre-sampled pool ([`masks`]); goal functions
//!   (`goal_fn(|t, len, rng| index)`) are called once per sampled window on this thread, with
//!   training sampling inline ([`goals`] says why: rhai is built without `sync`). Each callback
//!   call runs under the operation limit and the cancel flag.
//! - **State normalisation.** Models whose config says `state_normalization: "mean_std"` carry
//!   their training data's statistics (`m.normalization`, checkpoints); `evaluate`, `rollout` and
//!   `predictions` apply / undo them ([`crate::data::normalize`]).

pub mod api;
pub mod convert;
pub mod goals;
pub mod jobs;
pub mod masks;
pub mod show;

use crate::core::{JobBoard, WorkbenchCmd};
use crate::plugin_host::Registry;
use crate::runs::progress::{Progress, StderrProgress};
use api::Host;
use rhai::{AST, Dynamic, Engine, EvalAltResult, Position, Scope};
use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

pub use api::RunRow;

/// Where a line of output came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// `print` and the API's own messages (run summaries, mask previews).
    Print,
    /// `debug(...)`, prefixed with its source position.
    Debug,
}

pub type OutputSink = Arc<dyn Fn(OutputKind, &str) + Send + Sync>;
pub type ProgressSink = Arc<dyn Fn(&Progress) + Send + Sync>;

pub struct SessionOptions {
    /// Extra plugin files (`--plugin`), on top of discovery.
    pub plugins: Vec<PathBuf>,
    /// Root of run directories (default `./runs`).
    pub runs_dir: PathBuf,
    /// Where `dataset("name")` finds shipped datasets (default `$AUGUR_DATASETS` or `./datasets`).
    pub datasets_dir: PathBuf,
    /// rhai operations per evaluation (`eval_line` / `run_file`); 0 = unlimited.
    pub max_operations: u64,
    /// Masks sampled from a rhai mask closure per phase.
    pub mask_pool: usize,
    pub output: OutputSink,
    /// `None`: the headless stderr progress line.
    pub progress: Option<ProgressSink>,
    pub cancel: Arc<AtomicBool>,
    /// The job board `start`/`train` put jobs on (the workbench's, so its panes see them);
    /// `None`: a board of the session's own.
    pub jobs: Option<Arc<JobBoard>>,
    /// Wakes the thread that runs this session when a job needs it (the TUI's script worker);
    /// headless sessions answer jobs while they wait for them.
    pub wake: Option<Arc<dyn Fn() + Send + Sync>>,
    /// Where `show(...)` goes (the workbench panes); `None` in headless runs.
    pub panes: Option<Arc<dyn Fn(WorkbenchCmd) + Send + Sync>>,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self {
            plugins: Vec::new(),
            runs_dir: PathBuf::from(crate::runs::DEFAULT_ROOT),
            datasets_dir: std::env::var_os("AUGUR_DATASETS")
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from("datasets")),
            max_operations: 50_000_000,
            mask_pool: 4096,
            output: Arc::new(|kind, s| match kind {
                OutputKind::Print => println!("{s}"),
                OutputKind::Debug => eprintln!("{s}"),
            }),
            progress: None,
            cancel: Arc::new(AtomicBool::new(false)),
            jobs: None,
            wake: None,
            panes: None,
        }
    }
}

/// A script error with its place in the source.
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptError {
    /// The file (or `<repl:N>`) the error is in.
    pub source_name: String,
    /// 1-based; `None` when rhai gave no position.
    pub line: Option<usize>,
    pub column: Option<usize>,
    pub message: String,
    /// The offending source line.
    pub snippet: Option<String>,
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{}:{l}:{c}: {}", self.source_name, self.message)?,
            (Some(l), None) => write!(f, "{}:{l}: {}", self.source_name, self.message)?,
            _ => write!(f, "{}: {}", self.source_name, self.message)?,
        }
        if let (Some(l), Some(snippet)) = (self.line, &self.snippet) {
            let num = l.to_string();
            let pad = " ".repeat(num.len());
            write!(f, "\n{pad} |\n{num} | {snippet}")?;
            if let Some(c) = self.column {
                // Keep tabs so the caret lines up under the same characters.
                let lead: String =
                    snippet.chars().take(c.saturating_sub(1)).map(|ch| if ch == '\t' { '\t' } else { ' ' }).collect();
                write!(f, "\n{pad} | {lead}^")?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for ScriptError {}

/// A scripting session: one engine, a persistent scope (variables) and an accumulated AST
/// (functions), the host API bound to a plugin registry.
pub struct Session {
    engine: Engine,
    scope: Scope<'static>,
    ast: AST,
    host: Rc<Host>,
    sources: HashMap<String, String>,
    repl_lines: usize,
    cancel: Arc<AtomicBool>,
}

fn strip_position(s: &str) -> String {
    // rhai appends " (line N, position M)" to most messages.
    if let Some(i) = s.rfind(" (line ")
        && s.ends_with(')')
    {
        return s[..i].to_string();
    }
    s.to_string()
}

impl Session {
    /// Loads plugins (discovery plus `opts.plugins`) and sets up the sandboxed engine.
    pub fn new(opts: SessionOptions) -> Result<Self, String> {
        let registry = Registry::discover(&opts.plugins).map_err(|e| e.to_string())?;
        Ok(Self::with_registry(registry, opts))
    }

    pub fn with_registry(registry: Registry, opts: SessionOptions) -> Self {
        let progress: Box<dyn FnMut(&Progress) + Send> = match opts.progress.clone() {
            Some(p) => Box::new(move |x: &Progress| p(x)),
            None => {
                let mut line = StderrProgress::default();
                Box::new(move |x: &Progress| line.update(x))
            }
        };
        let mut datasets_dirs = vec![opts.datasets_dir.clone()];
        datasets_dirs.extend(crate::core::data_paths::search_dirs());
        datasets_dirs.dedup();
        let (goal_tx, goal_rx) = std::sync::mpsc::sync_channel(1024);
        let host = Rc::new(Host {
            registry,
            runs_root: opts.runs_dir.clone(),
            datasets_dirs,
            out: opts.output.clone(),
            progress: Arc::new(std::sync::Mutex::new(progress)),
            jobs: opts.jobs.clone().unwrap_or_default(),
            goal_tx,
            goal_rx,
            goal_servers: RefCell::new(HashMap::new()),
            next_id: std::cell::Cell::new(1),
            wake: opts.wake.clone(),
            panes: opts.panes.clone(),
            reaped: RefCell::new(HashMap::new()),
            shown_k: std::cell::Cell::new(None),
            shown_model: std::cell::Cell::new(None),
            cancel: opts.cancel.clone(),
            script: RefCell::new(None),
            runs: RefCell::new(Vec::new()),
            mask_pool: opts.mask_pool,
            specs: RefCell::new(HashMap::new()),
        });
        let mut engine = Engine::new();
        engine.set_max_operations(opts.max_operations);
        engine.set_max_call_levels(64);
        engine.set_max_expr_depths(64, 64);
        engine.set_max_string_size(1 << 20);
        engine.set_max_array_size(1 << 20);
        engine.set_max_map_size(100_000);
        engine.set_max_modules(0);
        engine.set_strict_variables(true);
        engine.set_fail_on_invalid_map_property(true);
        engine.disable_symbol("eval");
        let out = opts.output.clone();
        engine.on_print(move |s| out(OutputKind::Print, s));
        let out = opts.output.clone();
        engine.on_debug(move |s, src, pos| {
            let at = match (src, pos.line()) {
                (Some(src), Some(l)) => format!("{src}:{l}"),
                (None, Some(l)) => format!("line {l}"),
                _ => "debug".into(),
            };
            out(OutputKind::Debug, &format!("[{at}] {s}"))
        });
        let cancel = opts.cancel.clone();
        engine.on_progress(
            move |_ops| if cancel.load(Ordering::Relaxed) { Some(Dynamic::from("cancelled")) } else { None },
        );
        api::register(&mut engine, host.clone());
        Self {
            engine,
            scope: Scope::new(),
            ast: AST::empty(),
            host,
            sources: HashMap::new(),
            repl_lines: 0,
            cancel: opts.cancel,
        }
    }

    /// The flag that interrupts a running script (the same `Arc` as `SessionOptions::cancel`).
    pub fn cancel_flag(&self) -> Arc<AtomicBool> {
        self.cancel.clone()
    }

    /// The plugin registry the session uses.
    pub fn registry(&self) -> &Registry {
        &self.host.registry
    }

    /// Answers what running jobs ask of the engine (scripted goal samplers), without waiting.
    /// The TUI's script worker calls this between inputs.
    pub fn service_jobs(&mut self) {
        let caller = goals::Caller::Engine(&self.engine, &self.ast);
        self.host.pump(&caller, std::time::Duration::ZERO);
    }

    /// Waits for every job this session started (answering their goal questions), as a
    /// headless run does before it exits. Ctrl-C (the cancel flag) cancels them.
    pub fn finish_jobs(&mut self) {
        loop {
            let running: Vec<_> = self.host.jobs.jobs().into_iter().filter(|j| !j.is_done()).collect();
            if running.is_empty() {
                return;
            }
            if self.cancel.load(Ordering::Relaxed) {
                for j in &running {
                    j.request_cancel();
                }
            }
            let caller = goals::Caller::Engine(&self.engine, &self.ast);
            self.host.pump(&caller, std::time::Duration::from_millis(20));
        }
    }

    /// A value as the REPL prints it: API objects by their `to_string` (one readable line),
    /// everything else as rhai prints it.
    pub fn display(&mut self, v: &Dynamic) -> String {
        if v.is_unit() || v.is_int() || v.is_float() || v.is_bool() || v.is_string() || v.is_char() {
            return v.to_string();
        }
        let mut scope = Scope::new();
        scope.push_dynamic("__value", v.clone());
        self.engine.eval_with_scope::<String>(&mut scope, "to_string(__value)").unwrap_or_else(|_| v.to_string())
    }

    /// Evaluates one REPL entry: variables persist in the scope, functions in the accumulated
    /// AST. Returns the value of the last expression (`()` for statements).
    pub fn eval_line(&mut self, src: &str) -> Result<Dynamic, ScriptError> {
        self.repl_lines += 1;
        let name = format!("<repl:{}>", self.repl_lines);
        let r = self.eval_source(&name, src);
        if let Some(e) = self.host.script.borrow_mut().as_mut().filter(|(n, _)| n == "repl-session.rhai") {
            e.1.push_str(src);
            e.1.push('\n');
        } else {
            *self.host.script.borrow_mut() = Some(("repl-session.rhai".into(), format!("{src}\n")));
        }
        r
    }

    /// Runs a script file in this session (its variables and functions stay, as in the REPL).
    pub fn run_file(&mut self, path: &Path) -> Result<Dynamic, ScriptError> {
        let name = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| ScriptError {
            source_name: name.clone(),
            line: None,
            column: None,
            message: format!("cannot read the script: {e}"),
            snippet: None,
        })?;
        *self.host.script.borrow_mut() = Some((name.clone(), src.clone()));
        self.eval_source(&name, &src)
    }

    /// Runs source text under `name` (used for error messages and the run-dir copy).
    pub fn run_source(&mut self, name: &str, src: &str) -> Result<Dynamic, ScriptError> {
        *self.host.script.borrow_mut() = Some((name.to_string(), src.to_string()));
        self.eval_source(name, src)
    }

    fn eval_source(&mut self, name: &str, src: &str) -> Result<Dynamic, ScriptError> {
        self.cancel.store(false, Ordering::Relaxed);
        self.sources.insert(name.to_string(), src.to_string());
        let mut ast = self
            .engine
            .compile_with_scope(&self.scope, src)
            .map_err(|e| self.error(name, &EvalAltResult::ErrorParsing(*e.0, e.1)))?;
        ast.set_source(name);
        self.ast += ast;
        let r = self.engine.eval_ast_with_scope::<Dynamic>(&mut self.scope, &self.ast);
        self.ast.clear_statements();
        r.map_err(|e| self.error(name, &e))
    }

    fn error(&self, current: &str, err: &EvalAltResult) -> ScriptError {
        // Walk into function calls: report the innermost position, name the call chain.
        let mut e = err;
        let mut source = current.to_string();
        let mut chain = Vec::new();
        let mut pos = e.position();
        while let EvalAltResult::ErrorInFunctionCall(fname, src, inner, p) = e {
            if !p.is_none() && pos.is_none() {
                pos = *p;
            }
            if !fname.starts_with("anon$") {
                chain.push(fname.clone());
            }
            if !src.is_empty() {
                source = src.clone();
            }
            e = inner;
            if !e.position().is_none() {
                pos = e.position();
            }
        }
        let mut message = match e {
            EvalAltResult::ErrorRuntime(v, _) => v.to_string(),
            EvalAltResult::ErrorTerminated(_, _) => "script cancelled".to_string(),
            EvalAltResult::ErrorTooManyOperations(_) => {
                "the script ran past its operation limit (an endless loop?) and was stopped".to_string()
            }
            EvalAltResult::ErrorParsing(p, _) => format!("syntax error: {p}"),
            other => strip_position(&other.to_string()),
        };
        if !chain.is_empty() {
            message.push_str(&format!(
                " (in {})",
                chain.iter().map(|c| format!("{c}()")).collect::<Vec<_>>().join(" <- ")
            ));
        }
        let (line, column) = position(pos);
        let snippet =
            line.and_then(|l| self.sources.get(&source).and_then(|s| s.lines().nth(l - 1)).map(str::to_string));
        ScriptError { source_name: source, line, column, message, snippet }
    }

    /// Names that complete `prefix`: API functions, variables, script functions, keywords, and
    /// for `var.` prefixes the fields and methods of the variable's type.
    pub fn completions(&self, prefix: &str) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        if let Some((var, part)) = prefix.rsplit_once('.') {
            let members: Vec<String> = match self.scope.get(var) {
                Some(v) if v.is::<api::Env>() => {
                    [api::ENV_FIELDS, api::ENV_METHODS].concat().iter().map(|s| s.to_string()).collect()
                }
                Some(v) if v.is::<api::Ds>() => api::DS_FIELDS.iter().map(|s| s.to_string()).collect(),
                Some(v) if v.is::<api::Model>() => {
                    let m = v.clone().cast::<api::Model>();
                    let mut f: Vec<String> = api::MODEL_FIELDS.iter().map(|s| s.to_string()).collect();
                    f.extend(m.0.borrow().known.iter().filter(|k| !api::MODEL_FIELDS.contains(&k.as_str())).cloned());
                    f
                }
                Some(v) if v.is::<api::Rollout>() => {
                    [api::ROLLOUT_FIELDS, api::ROLLOUT_METHODS].concat().iter().map(|s| s.to_string()).collect()
                }
                Some(v) if v.is::<api::Record>() => {
                    let mut f: Vec<String> =
                        v.clone().cast::<api::Record>().map.keys().map(|k| k.to_string()).collect();
                    f.push("to_map".into());
                    f
                }
                Some(v) if v.is::<masks::ScriptRng>() => api::RNG_METHODS.iter().map(|s| s.to_string()).collect(),
                Some(v) if v.is_map() => v.clone().cast::<rhai::Map>().keys().map(|k| k.to_string()).collect(),
                _ => vec![],
            };
            out.extend(members.into_iter().filter(|m| m.starts_with(part)).map(|m| format!("{var}.{m}")));
        } else {
            const KEYWORDS: &[&str] = &[
                "let", "const", "fn", "if", "else", "for", "in", "while", "loop", "break", "continue", "return",
                "throw", "try", "catch", "true", "false", "print", "debug",
            ];
            let names = api::FUNCTIONS.iter().chain(KEYWORDS).map(|s| s.to_string());
            let vars = self.scope.iter_raw().map(|(n, _, _)| n.to_string());
            let fns = self.ast.iter_functions().map(|f| f.name.to_string());
            out.extend(names.chain(vars).chain(fns).filter(|n| n.starts_with(prefix)));
        }
        out.sort();
        out.dedup();
        out
    }

    /// The runs this session created, in order.
    pub fn runs(&self) -> Vec<RunRow> {
        self.host.runs.borrow().clone()
    }

    /// A plain-text table of [`Session::runs`] (empty string when there are none).
    pub fn summary_table(&self) -> String {
        let runs = self.host.runs.borrow();
        if runs.is_empty() {
            return String::new();
        }
        let rows: Vec<[String; 5]> = runs
            .iter()
            .map(|r| {
                [
                    r.kind.clone(),
                    r.model.clone(),
                    r.detail.clone(),
                    format!("{:.1}", r.wall_s),
                    r.dir.display().to_string(),
                ]
            })
            .collect();
        let header = ["kind", "model", "result", "time_s", "run"];
        let mut w: Vec<usize> = header.iter().map(|h| h.len()).collect();
        for r in &rows {
            for (i, c) in r.iter().enumerate() {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let line = |cells: Vec<&str>| api::misc::pad_row(&cells, &w);
        let mut out = line(header.to_vec());
        for r in &rows {
            out.push('\n');
            out.push_str(&line(r.iter().map(String::as_str).collect()));
        }
        out
    }
}

fn position(p: Position) -> (Option<usize>, Option<usize>) {
    (p.line(), p.position())
}
