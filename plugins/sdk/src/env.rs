//! The safe environment trait and the `extern "C"` thunks that expose it.

use crate::abi::*;
use crate::buffers::write_to;
use crate::error::{Error, Result, expect_len};
use crate::guard::{guarded, parse_json_arg, write_error};
use crate::spec::EnvSpec;
use serde_json::Value;

/// The outcome of one step (the observation goes to the caller's buffer).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Step {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// Extra information as a JSON object; `None` sends nothing (cheapest).
    pub info: Option<Value>,
}

/// An environment, implemented by a plugin author. Slice arguments already have the sizes the
/// spec promises: the thunks check them and answer `INVALID_ARGUMENT` otherwise.
pub trait Env: Send + 'static {
    /// Called once, when the instance is created; the thunks cache it.
    fn spec(&self) -> EnvSpec;
    /// Starts an episode from `seed`; fills `obs`; returns an info object.
    fn reset(&mut self, seed: u64, options: &Value, obs: &mut [f32]) -> Result<Value>;
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step>;
    fn set_goal(&mut self, goal: &[f32]) -> Result<()>;
    fn goal(&self, out: &mut [f32]) -> Result<()>;
    /// Opaque bytes such that `set_state` of them makes later steps bit-identical.
    fn state(&self) -> Result<Vec<u8>> {
        Err(Error::unsupported("this env has no simulator state access"))
    }
    fn set_state(&mut self, _state: &[u8]) -> Result<()> {
        Err(Error::unsupported("this env has no simulator state access"))
    }
    /// At most `rows` lines of at most `cols` characters.
    fn render_text(&self, _cols: u32, _rows: u32, _overlay: &[AugurOverlayPoint]) -> Result<String> {
        Err(Error::unsupported("this env has no text rendering"))
    }
}

/// One env id a plugin offers and how to build it from its JSON config.
#[derive(Clone, Copy)]
pub struct EnvRegistration {
    pub id: &'static str,
    /// Empty: the plugin's version.
    pub version: &'static str,
    pub description: &'static str,
    /// Called with the requested id and the config object (`{}` when none was given).
    pub create: fn(id: &str, config: &Value) -> Result<Box<dyn Env>>,
    /// The env's scripted demonstrator (ABI 1.1), if it offers one.
    pub demonstrator: Option<&'static crate::demonstrator::DemonstratorRegistration>,
}

impl EnvRegistration {
    pub const fn new(
        id: &'static str,
        description: &'static str,
        create: fn(&str, &Value) -> Result<Box<dyn Env>>,
    ) -> Self {
        Self { id, version: "", description, create, demonstrator: None }
    }

    /// The same registration, offering `demonstrator` for data collection (`augur collect`).
    pub const fn with_demonstrator(self, demonstrator: &'static crate::demonstrator::DemonstratorRegistration) -> Self {
        Self { demonstrator: Some(demonstrator), ..self }
    }
}

/// What an SDK env instance pointer points to.
pub(crate) struct EnvCell {
    env: Box<dyn Env>,
    spec: EnvSpec,
    spec_json: String,
    pub(crate) poisoned: bool,
}

impl crate::guard::Poison for EnvCell {
    fn poisoned(&mut self) -> &mut bool {
        &mut self.poisoned
    }
}

pub(crate) unsafe extern "C" fn create(
    factory: *const AugurEnvFactory,
    config: AugurStr,
    instance_out: *mut AugurInstance,
    vtable_out: *mut *const AugurEnvVtable,
    error: *const AugurWriter,
) -> AugurStatus {
    crate::guard::guarded_free(error, || {
        // SAFETY: `factory` is null or the host's pointer into our leaked 'static factory table, whose `user_data` is
        // the leaked `&'static EnvRegistration` set in `Plugin::new`; `as_ref` maps null to `None` in both.
        let reg = unsafe { factory.as_ref() }
            .and_then(|f| unsafe { (f.user_data as *const EnvRegistration).as_ref() })
            .ok_or_else(|| Error::invalid("null factory"))?;
        if instance_out.is_null() || vtable_out.is_null() {
            return Err(Error::invalid("null out pointer"));
        }
        let config = parse_json_arg("config", config)?;
        let env = (reg.create)(reg.id, &config)?;
        let spec = env.spec();
        spec.check().map_err(|e| Error::failed(format!("env '{}' produced a bad spec: {e}", reg.id)))?;
        let spec_json = serde_json::to_string(&spec)?;
        let cell = Box::new(EnvCell { env, spec, spec_json, poisoned: false });
        // SAFETY: both out pointers are non-null (checked above) and host-owned, writable for this call; the instance
        // is a fresh `Box<EnvCell>` that the host frees through our `destroy`.
        unsafe {
            *instance_out = Box::into_raw(cell).cast();
            *vtable_out = &VTABLE;
        }
        Ok(())
    })
}

pub(crate) static VTABLE: AugurEnvVtable = AugurEnvVtable {
    struct_size: struct_size_of::<AugurEnvVtable>(),
    destroy,
    spec,
    reset,
    step,
    step_batch,
    set_goal,
    get_goal,
    get_state,
    set_state,
    render_text,
};

unsafe extern "C" fn destroy(env: AugurInstance) {
    if !env.is_null() {
        // Dropping may run plugin code that panics; never let it unwind into the host.
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: `env` is non-null and came from `Box::into_raw` in `create`; the ABI allows destroy once and no
            // call on the instance afterwards, so we own it.
            drop(unsafe { Box::from_raw(env as *mut EnvCell) })
        }));
    }
}

unsafe extern "C" fn spec(env: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `env` is an `EnvCell` from our `create` (the host passes instances with the vtable they came with), never
    // concurrently ([instance]); `out` and `error` are null or host writers valid for this call.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            write_to(out, c.spec_json.as_bytes());
            Ok(())
        })
    }
}

unsafe extern "C" fn reset(
    env: AugurInstance,
    seed: u64,
    options: AugurStr,
    obs_out: AugurF32Mut,
    info: *const AugurWriter,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance], as in `spec`); `obs_out` is a host-owned buffer of `len` f32s,
    // unaliased for this call (its length is checked first); `options`, `info` and `error` are lent for the call.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            expect_len("observation buffer", obs_out.len, c.spec.observation.dim)?;
            let options = parse_json_arg("options", options)?;
            let info_value = c.env.reset(seed, &options, obs_out.as_mut_slice())?;
            write_to(info, serde_json::to_string(&info_value)?.as_bytes());
            Ok(())
        })
    }
}

fn step_one(c: &mut EnvCell, action: &[f32], obs: &mut [f32]) -> Result<Step> {
    expect_len("action", action.len(), c.spec.action.dim)?;
    expect_len("observation buffer", obs.len(), c.spec.observation.dim)?;
    if let Some(i) = action.iter().position(|a| !a.is_finite()) {
        return Err(Error::invalid(format!("action[{i}] is {}", action[i])));
    }
    c.env.step(action, obs)
}

unsafe extern "C" fn step(
    env: AugurInstance,
    action: AugurF32View,
    obs_out: AugurF32Mut,
    result: *mut AugurStepResult,
    info: *const AugurWriter,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance]); `action`, `obs_out` and `result` are host-owned, valid and
    // mutually unaliased for this call (a null `result` is rejected); `info`/`error` are null or host writers.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            let result = result.as_mut().ok_or_else(|| Error::invalid("null result pointer"))?;
            let s = step_one(c, action.as_slice(), obs_out.as_mut_slice())?;
            *result =
                AugurStepResult { reward: s.reward, terminated: s.terminated as u8, truncated: s.truncated as u8 };
            if let Some(v) = s.info {
                write_to(info, serde_json::to_string(&v)?.as_bytes());
            }
            Ok(())
        })
    }
}

unsafe extern "C" fn step_batch(
    envs: *const AugurInstance,
    count: usize,
    actions: AugurF32View,
    obs_out: AugurF32Mut,
    results: *mut AugurStepResult,
    error: *const AugurWriter,
) -> AugurStatus {
    if count == 0 {
        return AugurStatus::OK;
    }
    if envs.is_null() || results.is_null() {
        // SAFETY: `error` is null or the host's writer for this call, used on the calling thread ([same thread]).
        unsafe { write_error(error, "null instance or result array") };
        return AugurStatus::INVALID_ARGUMENT;
    }
    // SAFETY: non-null (checked above) and `count` > 0; the ABI lends `count` instance pointers for this call.
    let envs = unsafe { core::slice::from_raw_parts(envs, count) };
    // SAFETY: host-owned views lent for this call; `obs_out` is writable and aliases neither `actions` nor the
    // results (ABI); null pointers give empty slices, which the size check below rejects.
    let (actions, obs) = unsafe { (actions.as_slice(), obs_out.as_mut_slice()) };
    // SAFETY: non-null (checked above); the ABI gives `count` writable, host-owned results for this call.
    let results = unsafe { core::slice::from_raw_parts_mut(results, count) };
    // Check every size before stepping anything, so a size error leaves no instance advanced.
    let mut dims = Vec::with_capacity(count);
    for (i, &env) in envs.iter().enumerate() {
        // SAFETY: each non-null entry is an `EnvCell` of this vtable (ABI: instances of the same vtable) and nothing
        // else runs on it during this call ([instance]); this shared borrow ends before any instance is stepped.
        let Some(cell) = (unsafe { (env as *const EnvCell).as_ref() }) else {
            // SAFETY: `error` is null or the host's writer for this call, used on the calling thread.
            unsafe { write_error(error, &format!("instance {i} of the batch is null")) };
            return AugurStatus::INVALID_ARGUMENT;
        };
        dims.push((cell.spec.action.dim, cell.spec.observation.dim));
    }
    let (a_need, o_need) = dims.iter().fold((0, 0), |(a, o), (ad, od)| (a + ad, o + od));
    if a_need != actions.len() || o_need != obs.len() {
        // SAFETY: `error` is null or the host's writer for this call, used on the calling thread.
        unsafe {
            write_error(
                error,
                &format!(
                    "batch of {count}: need {a_need} action values and an observation buffer of {o_need}; got {} and {}",
                    actions.len(),
                    obs.len()
                ),
            )
        };
        return AugurStatus::INVALID_ARGUMENT;
    }
    // Instances are independent, so large batches are split over the cores.
    let threads = if count >= PARALLEL_BATCH_MIN {
        std::thread::available_parallelism().map_or(1, |n| n.get()).min(count)
    } else {
        1
    };
    let per = count.div_ceil(threads);
    let mut jobs = Vec::with_capacity(threads);
    let (mut a_rest, mut o_rest, mut r_rest) = (actions, obs, results);
    for t in 0..threads {
        let lo = t * per;
        let hi = ((t + 1) * per).min(count);
        let (an, on) = dims[lo..hi].iter().fold((0, 0), |(a, o), (ad, od)| (a + ad, o + od));
        let (a, ar) = a_rest.split_at(an);
        let (o, or) = std::mem::take(&mut o_rest).split_at_mut(on);
        let (r, rr) = std::mem::take(&mut r_rest).split_at_mut(hi - lo);
        (a_rest, o_rest, r_rest) = (ar, or, rr);
        jobs.push(BatchJob {
            first: lo,
            envs: SendPtrs(&envs[lo..hi]),
            dims: &dims[lo..hi],
            actions: a,
            obs: o,
            results: r,
        });
    }
    let failures: Vec<(AugurStatus, String)> = if threads == 1 {
        jobs.into_iter().filter_map(BatchJob::run).collect()
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = jobs.into_iter().map(|j| s.spawn(move || j.run())).collect();
            handles
                .into_iter()
                .filter_map(|h| {
                    h.join().unwrap_or_else(|_| Some((AugurStatus::PANIC, "a batch worker panicked".into())))
                })
                .collect()
        })
    };
    match failures.into_iter().next() {
        None => AugurStatus::OK,
        Some((status, message)) => {
            // SAFETY: `error` is null or the host's writer for this call; the workers have joined, so this runs on the
            // calling thread ([same thread]) and the workers only ever wrote to their own `VecWriter`s.
            unsafe { write_error(error, &message) };
            status
        }
    }
}

/// Below this many instances a batch is stepped on the calling thread.
const PARALLEL_BATCH_MIN: usize = 16;

/// Instance pointers of one batch slice. Each instance is distinct (the ABI requires it) and
/// `Env: Send`, so a slice can be stepped on another thread.
struct SendPtrs<'a>(&'a [AugurInstance]);
// SAFETY: the pointers are distinct `EnvCell`s (the ABI requires distinct instances) whose `Env` is `Send`, and
// each slice is stepped by exactly one worker inside `thread::scope`, so no instance is shared between threads.
unsafe impl Send for SendPtrs<'_> {}

struct BatchJob<'a> {
    first: usize,
    envs: SendPtrs<'a>,
    dims: &'a [(usize, usize)],
    actions: &'a [f32],
    obs: &'a mut [f32],
    results: &'a mut [AugurStepResult],
}

impl BatchJob<'_> {
    /// Steps the slice in order; the first failure stops it and is returned.
    fn run(self) -> Option<(AugurStatus, String)> {
        let (mut a_off, mut o_off) = (0usize, 0usize);
        for (k, (&env, &(ad, od))) in self.envs.0.iter().zip(self.dims).enumerate() {
            let i = self.first + k;
            let mut message = crate::buffers::VecWriter::new();
            // SAFETY: `env` is a non-null `EnvCell` of this batch (checked above), stepped only by this worker
            // ([instance]); the error writer is this thread's own `message`, which outlives the call.
            let status = unsafe {
                guarded(env, &message.as_abi(), |c: &mut EnvCell| {
                    let s = step_one(c, &self.actions[a_off..a_off + ad], &mut self.obs[o_off..o_off + od])
                        .map_err(|e| e.prefixed(&format!("instance {i}")))?;
                    self.results[k] = AugurStepResult {
                        reward: s.reward,
                        terminated: s.terminated as u8,
                        truncated: s.truncated as u8,
                    };
                    Ok(())
                })
            };
            if status != AugurStatus::OK {
                let mut m = message.into_string_lossy();
                if status == AugurStatus::PANIC || status == AugurStatus::POISONED {
                    m = format!("instance {i}: {m}");
                }
                return Some((status, m));
            }
            a_off += ad;
            o_off += od;
        }
        None
    }
}

unsafe extern "C" fn set_goal(env: AugurInstance, goal: AugurF32View, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance]); `goal` is a host view lent for this call; `error` is null or a
    // host writer valid for the call.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            let g = goal.as_slice();
            expect_len("goal", g.len(), c.spec.goal.dim)?;
            c.env.set_goal(g)
        })
    }
}

unsafe extern "C" fn get_goal(env: AugurInstance, goal_out: AugurF32Mut, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance]); `goal_out` is a host-owned, unaliased buffer of `len` f32s for
    // this call (length checked first); `error` is null or a host writer.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            expect_len("goal buffer", goal_out.len, c.spec.goal.dim)?;
            c.env.goal(goal_out.as_mut_slice())
        })
    }
}

unsafe extern "C" fn get_state(env: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance]); `out` and `error` are null or host writers valid for this call.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            let bytes = c.env.state()?;
            write_to(out, &bytes);
            Ok(())
        })
    }
}

unsafe extern "C" fn set_state(env: AugurInstance, state: AugurBytes, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance]); `state` is a host byte view lent for this call (the env copies
    // what it keeps); `error` is null or a host writer.
    unsafe { guarded(env, error, |c: &mut EnvCell| c.env.set_state(state.as_slice())) }
}

unsafe extern "C" fn render_text(
    env: AugurInstance,
    cols: u32,
    rows: u32,
    overlay: *const AugurOverlayPoint,
    overlay_len: usize,
    out: *const AugurWriter,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: `env` is our `EnvCell` ([instance]); `overlay` lends `overlay_len` points for this call (null or
    // empty gives `&[]`); `out` and `error` are null or host writers valid for the call.
    unsafe {
        guarded(env, error, |c: &mut EnvCell| {
            let points: &[AugurOverlayPoint] = if overlay_len == 0 || overlay.is_null() {
                &[]
            } else {
                core::slice::from_raw_parts(overlay, overlay_len)
            };
            let text = c.env.render_text(cols, rows, points)?;
            write_to(out, text.as_bytes());
            Ok(())
        })
    }
}
