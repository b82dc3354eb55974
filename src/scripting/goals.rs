//! Training goal samplers as script values: the built-in strategies of [`crate::data::goal`]
//! and user-defined rhai goal functions.
//!
//! A goal function is `|t, len, rng| -> index` (or `|t, len, rng, traj| -> index`): `t` is the
//! last step of the window, `len` the trajectory's length (both relative to the trajectory's
//! start), `rng` the seeded script `Rng`, `traj` a read-only [`Trajectory`] (`traj.state(i)`,
//! `traj.action(i)`, `traj.reward(i)`, `traj.len`, `traj.episode`); it returns the index of the
//! goal state in `t..=len − 1`. The answer is checked (an integer, in range) and an error names
//! the function, the value it returned and the valid range.
//!
//! **Where it runs.** Training runs in a job thread ([`crate::core::jobs`]); each window's goal
//! question travels to the script thread ([`RemoteGoal`] → [`GoalServer`]), which answers
//! between REPL inputs and while a script waits for the job.
//!
//! **Why not on the job thread.** rhai closures are not `Send` (this build leaves rhai's `sync` feature off:
//! with it every API object — envs, models, datasets, rollouts, the host — would have to be
//! `Send + Sync`, i.e. `Arc<Mutex<…>>` instead of `Rc<RefCell<…>>`, and the TUI's script worker
//! relies on the engine staying on its thread), so a goal function cannot run on the prefetching
//! sampler thread. Unlike the mask closures (a pre-sampled pool, [`super::masks`]), a goal
//! depends on (t, len) of every window, so a pool would not reproduce its distribution: instead
//! the job samples **inline** (no prefetch) and asks the script thread once per window
//! ([`crate::data::sampler::Sampler::next_batch_with_goals`]), so the function runs exactly as
//! written. Each call runs under the script's operation limit (an endless loop is stopped).

use super::convert::{RR, fail, float_array, unknown_field};
use super::masks::ScriptRng;
use crate::data::goal::GoalStrategy;
use crate::data::sampler::{GoalIndexFn, Sampler, SamplerConfig};
use crate::data::{Dataset, Rng};
use augur_plugin::fields;
use rhai::{AST, Dynamic, Engine, EvalAltResult, FnPtr, FuncArgs, Map, NativeCallContext, Position};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{RecvTimeoutError, SyncSender, sync_channel};
use std::time::Duration;

/// The script-side `GoalSampler` object.
#[derive(Clone, Debug)]
pub enum GoalSampler {
    Builtin(GoalStrategy),
    /// `goal_fn(|t, len, rng| ...)`.
    Script(FnPtr),
}

impl GoalSampler {
    pub fn describe(&self) -> String {
        match self {
            GoalSampler::Builtin(g) => g.script_name(),
            GoalSampler::Script(f) => {
                format!("goal_fn({})", if f.fn_name().starts_with("anon$") { "closure" } else { f.fn_name() })
            }
        }
    }
}

/// Accepts a `GoalSampler` or a bare closure (as `goal_fn(closure)`).
pub fn sampler_from(d: &Dynamic) -> RR<GoalSampler> {
    if let Some(g) = d.clone().try_cast::<GoalSampler>() {
        return Ok(g);
    }
    if let Some(f) = d.clone().try_cast::<FnPtr>() {
        return Ok(GoalSampler::Script(f));
    }
    fail(format!(
        "the train option 'goal' takes a goal sampler: goal_uniform_future(), goal_geometric(p), goal_final(), goal_released() or goal_fn(|t, len, rng| index); got {}",
        d.type_name()
    ))
}

/// What a 4-argument goal function receives: one trajectory of the dataset, read-only, in raw
/// units.
#[derive(Clone)]
pub struct Trajectory {
    pub ds: Arc<Dataset>,
    pub episode: usize,
    pub start: usize,
    pub len: usize,
}

pub const TRAJECTORY_FIELDS: &[&str] = &["len", "episode"];
pub const TRAJECTORY_METHODS: &[&str] = &["state", "action", "reward"];

impl Trajectory {
    fn row(&self, what: &str, i: i64) -> RR<usize> {
        if i < 0 || i as usize >= self.len {
            return fail(format!("traj.{what}({i}): the trajectory has steps 0..={}", self.len as i64 - 1));
        }
        Ok(self.start + i as usize)
    }
    pub fn state(&self, i: i64) -> RR<Dynamic> {
        Ok(float_array(self.ds.observation(self.row("state", i)?)))
    }
    pub fn action(&self, i: i64) -> RR<Dynamic> {
        Ok(float_array(self.ds.action(self.row("action", i)?)))
    }
    pub fn reward(&self, i: i64) -> RR<f64> {
        Ok(self.ds.rewards[self.row("reward", i)?])
    }
    pub fn get(&self, prop: &str) -> RR<Dynamic> {
        Ok(match prop {
            "len" => (self.len as i64).into(),
            "episode" => (self.episode as i64).into(),
            other => return Err(unknown_field("Trajectory", other, &[TRAJECTORY_FIELDS, TRAJECTORY_METHODS].concat())),
        })
    }
}

fn is_not_found_for(e: &EvalAltResult, name: &str) -> bool {
    matches!(e, EvalAltResult::ErrorFunctionNotFound(sig, _) if sig.starts_with(name))
}

/// Who runs a script callback: a native function's context (inside a call such as `wait`,
/// `preview_goals`), or the session's engine and accumulated AST (the REPL idle between inputs).
pub enum Caller<'a, 'c> {
    Ctx(&'a NativeCallContext<'c>),
    Engine(&'a Engine, &'a AST),
}

impl Caller<'_, '_> {
    fn call(&self, f: &FnPtr, args: impl FuncArgs) -> Result<Dynamic, Box<EvalAltResult>> {
        match self {
            Caller::Ctx(c) => f.call_within_context(c, args),
            Caller::Engine(e, a) => f.call(e, a, args),
        }
    }
}

/// A rhai goal function with its random stream; lives on the script thread. Training jobs
/// reach it through [`RemoteGoal`] (the sampler runs on the job's thread, the function here).
pub struct GoalServer {
    f: FnPtr,
    rng: ScriptRng,
    /// 3 or 4 parameters, learned at the first call.
    arity: Option<usize>,
    /// The last rhai error (kept whole so the session reports its position and kind).
    pub error: Option<Box<EvalAltResult>>,
    pub calls: u64,
}

impl GoalServer {
    pub fn new(f: FnPtr, seed: u64) -> Self {
        // A stream of its own, so goal draws do not shift the sampler's windows and masks.
        let rng = ScriptRng(Rc::new(RefCell::new(Rng::new(seed ^ 0x676f_616c))));
        Self { f, rng, arity: None, error: None, calls: 0 }
    }

    fn shown(&self) -> String {
        let name = self.f.fn_name();
        if name.starts_with("anon$") { "the goal closure".into() } else { format!("goal function '{name}'") }
    }

    pub fn call(&mut self, caller: &Caller, ds: &Arc<Dataset>, episode: usize, t: usize, len: usize) -> RR<usize> {
        self.calls += 1;
        let (ti, li) = (t as i64, len as i64);
        let traj = || {
            let start = ds.episodes[episode].start;
            Trajectory { ds: ds.clone(), episode, start, len }
        };
        let out: Dynamic = match self.arity {
            Some(4) => caller.call(&self.f, (ti, li, self.rng.clone(), traj()))?,
            Some(_) => caller.call(&self.f, (ti, li, self.rng.clone()))?,
            None => match caller.call(&self.f, (ti, li, self.rng.clone())) {
                Err(e) if is_not_found_for(&e, self.f.fn_name()) => {
                    let out = caller.call(&self.f, (ti, li, self.rng.clone(), traj())).map_err(
                        |e| -> Box<EvalAltResult> {
                            if is_not_found_for(&e, self.f.fn_name()) {
                                format!("{} must take (t, len, rng) or (t, len, rng, traj)", self.shown()).into()
                            } else {
                                e
                            }
                        },
                    )?;
                    self.arity = Some(4);
                    out
                }
                r => {
                    let out = r?;
                    self.arity = Some(3);
                    out
                }
            },
        };
        let range = format!("{t}..={}", len - 1);
        let idx = match out.as_int() {
            Ok(i) => i,
            Err(ty) => {
                let hint = if out.is_float() { " (use .to_int() or floor() on a float)" } else { "" };
                let mut value = out.to_string();
                if value.len() > 40 {
                    value.truncate(40);
                    value.push('…');
                }
                return fail(format!(
                    "{} returned a {ty} ({value}) for the window ending at t = {t} of a {len}-step trajectory; it must return an integer goal index in {range} (t..=len − 1){hint}",
                    self.shown()
                ));
            }
        };
        if idx < ti || idx >= li {
            return fail(format!(
                "{} returned {idx} for the window ending at t = {t} of a {len}-step trajectory (episode {episode}); the goal index must be in {range} (t..=len − 1)",
                self.shown()
            ));
        }
        Ok(idx as usize)
    }

    /// Answers one call, keeping a failure's rhai error for [`Self::take_error`].
    pub fn answer(
        &mut self,
        caller: &Caller,
        ds: &Arc<Dataset>,
        episode: usize,
        t: usize,
        len: usize,
    ) -> Result<usize, String> {
        match self.call(caller, ds, episode, t, len) {
            Ok(i) => Ok(i),
            Err(e) => {
                let msg = e.to_string();
                self.error = Some(e);
                Err(msg)
            }
        }
    }

    /// The error to hand back to the script after a failed batch: the closure's own rhai error
    /// (position and kind intact, e.g. the operation limit), marked as coming from the goal
    /// function.
    pub fn take_error(&mut self) -> Option<Box<EvalAltResult>> {
        self.error
            .take()
            .map(|e| Box::new(EvalAltResult::ErrorInFunctionCall("goal_fn".into(), String::new(), e, Position::NONE)))
    }
}

/// One question of a job's sampler to a [`GoalServer`] on the script thread.
pub struct GoalCall {
    pub server: u64,
    pub ds: Arc<Dataset>,
    pub episode: usize,
    pub t: usize,
    pub len: usize,
    pub reply: SyncSender<Result<usize, String>>,
}

/// A job's side of a scripted goal sampler: each window's question goes to the script thread,
/// which answers when it is idle or waiting for a job (`wait`, `train`). The job waits for the
/// answer (a cancelled job stops waiting).
pub struct RemoteGoal {
    pub server: u64,
    pub ds: Arc<Dataset>,
    pub tx: SyncSender<GoalCall>,
    pub wake: Option<Arc<dyn Fn() + Send + Sync>>,
    pub cancel: Arc<AtomicBool>,
}

impl GoalIndexFn for RemoteGoal {
    fn goal_index(&mut self, episode: usize, t: usize, len: usize) -> Result<usize, String> {
        let (reply, answer) = sync_channel(1);
        let call = GoalCall { server: self.server, ds: self.ds.clone(), episode, t, len, reply };
        self.tx.send(call).map_err(|_| "the script engine that runs the goal function has stopped".to_string())?;
        if let Some(w) = &self.wake {
            w();
        }
        loop {
            match answer.recv_timeout(Duration::from_millis(50)) {
                Ok(r) => return r,
                Err(RecvTimeoutError::Timeout) if self.cancel.load(Ordering::Relaxed) => {
                    return Err("cancelled while waiting for the goal function".into());
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err("the script engine that runs the goal function has stopped".into());
                }
            }
        }
    }
}

/// A goal function called in place, for the duration of one native call (`preview_goals`).
pub struct ScriptGoal<'a, 'c> {
    ctx: &'a NativeCallContext<'c>,
    server: GoalServer,
    ds: Arc<Dataset>,
}

impl<'a, 'c> ScriptGoal<'a, 'c> {
    pub fn new(ctx: &'a NativeCallContext<'c>, f: FnPtr, ds: Arc<Dataset>, seed: u64) -> Self {
        Self { ctx, server: GoalServer::new(f, seed), ds }
    }

    pub fn take_error(&mut self) -> Option<Box<EvalAltResult>> {
        self.server.take_error()
    }
}

impl GoalIndexFn for ScriptGoal<'_, '_> {
    fn goal_index(&mut self, episode: usize, t: usize, len: usize) -> Result<usize, String> {
        let caller = Caller::Ctx(self.ctx);
        self.server.answer(&caller, &self.ds, episode, t, len)
    }
}

/// A built-in strategy behind the same interface (for previews).
struct Builtin {
    strategy: GoalStrategy,
    rng: Rng,
}

impl GoalIndexFn for Builtin {
    fn goal_index(&mut self, _episode: usize, t: usize, len: usize) -> Result<usize, String> {
        Ok(self.strategy.sample_index(t, len - 1, &mut self.rng).unwrap_or(len - 1))
    }
}

/// Records every answer of the wrapped chooser, in batch order.
struct Recorder<'g> {
    inner: &'g mut dyn GoalIndexFn,
    seen: Vec<(usize, usize, usize, usize)>,
}

impl GoalIndexFn for Recorder<'_> {
    fn goal_index(&mut self, episode: usize, t: usize, len: usize) -> Result<usize, String> {
        let g = self.inner.goal_index(episode, t, len)?;
        self.seen.push((episode, t, len, g));
        Ok(g)
    }
}

/// `n` windows drawn by the real sampler with goals from `g`: rows
/// `#{ episode, t, len, goal, goal_state }` (`goal_state`: the batch's goal vector, the full
/// state).
pub fn preview(ctx: &NativeCallContext, g: &GoalSampler, ds: Arc<Dataset>, n: usize, seed: u64) -> RR<Vec<Map>> {
    if n == 0 {
        return Ok(vec![]);
    }
    let cfg = SamplerConfig { batch_size: n, k: 1, future_len: 0, seed, ..Default::default() };
    let spec = fields_goals();
    let mut sampler = Sampler::new(ds.clone(), cfg, &spec).map_err(|e| e.to_string())?;
    let mut script = match g {
        GoalSampler::Script(f) => Some(ScriptGoal::new(ctx, f.clone(), ds.clone(), seed)),
        GoalSampler::Builtin(_) => None,
    };
    let mut builtin = match g {
        GoalSampler::Builtin(s) => Some(Builtin { strategy: s.clone(), rng: Rng::new(seed) }),
        GoalSampler::Script(_) => None,
    };
    let inner: &mut dyn GoalIndexFn = match (script.as_mut(), builtin.as_mut()) {
        (Some(s), _) => s,
        (None, Some(b)) => b,
        (None, None) => return fail("preview_goals: no goal sampler"),
    };
    let mut rec = Recorder { inner, seen: Vec::with_capacity(n) };
    let batch = sampler.next_batch_with_goals(&mut rec);
    let seen = std::mem::take(&mut rec.seen);
    let batch = match batch {
        Ok(b) => b,
        Err(e) => return Err(script.as_mut().and_then(ScriptGoal::take_error).unwrap_or_else(|| e.into())),
    };
    let goals = batch.iter().find(|(name, _)| name == fields::GOALS).and_then(|(_, t)| t.as_f32()).unwrap_or(&[]);
    let od = ds.observation_dim;
    Ok(seen
        .iter()
        .enumerate()
        .map(|(i, &(episode, t, len, goal))| {
            let mut m = Map::new();
            m.insert("episode".into(), (episode as i64).into());
            m.insert("t".into(), (t as i64).into());
            m.insert("len".into(), (len as i64).into());
            m.insert("goal".into(), (goal as i64).into());
            m.insert("goal_state".into(), float_array(goals.get(i * od..(i + 1) * od).unwrap_or(&[])));
            m
        })
        .collect())
}

fn fields_goals() -> Vec<augur_plugin::spec::FieldSpec> {
    crate::data::sampler::all_fields().into_iter().filter(|f| f.name == fields::GOALS).collect()
}
