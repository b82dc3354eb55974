//! A safe handle to one env instance living in a plugin.

use super::call::{Backend, CallError, Health, checked, create_checked};
use super::discovery::file_label;
use super::isolation::Failure;
use super::isolation::server::tag;
use super::isolation::wire::{Fields, Frame};
use super::loader::{EnvFactory, FactoryHandle, abi_vtable};
use augur_plugin::abi::*;
use augur_plugin::buffers::VecWriter;
use augur_plugin::spec::EnvSpec;
use serde_json::Value;

/// Scalars of one step; the observation went to the caller's buffer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutcome {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// One step with everything owned.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    pub observation: Vec<f32>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: Value,
}

/// An env instance. [instance]: usable from any thread, one at a time (it is `Send`, not `Sync`).
pub struct EnvInstance {
    backend: Backend<AugurEnvVtable>,
    spec: EnvSpec,
    target: String,
    health: Health,
    info: VecWriter,
    site: Site,
}

/// Where in its life the instance is, for fault messages: "at episode 3 step 2".
#[derive(Default)]
struct Site {
    name: SiteName,
    episode: u64,
    step: u64,
}

impl FaultSite for Site {
    fn name(&self) -> &SiteName {
        &self.name
    }
    fn at(&self, function: &str) -> String {
        match function {
            "step" | "step_batch" => format!("at episode {} step {}", self.episode, self.step),
            "reset" => format!("at reset {}", self.episode),
            "create" | "spec" => "while creating the instance".into(),
            _ => format!("in episode {} after step {}", self.episode, self.step),
        }
    }
}

// SAFETY: the ABI's env functions (destroy too) are [instance]: any thread, never concurrently; every plugin
// call here takes `&mut self` or runs in drop, and the type is not `Sync`. A remote instance is a socket.
unsafe impl Send for EnvInstance {}

fn parse_info(target: &str, function: &'static str, w: &mut VecWriter) -> Result<Value, CallError> {
    if w.buf.iter().all(|b| b.is_ascii_whitespace()) {
        return Ok(Value::Object(Default::default()));
    }
    serde_json::from_slice(&w.buf).map_err(|e| CallError {
        target: target.into(),
        function,
        status: AugurStatus::ERROR,
        message: format!("the plugin wrote invalid info JSON: {e}"),
    })
}

abi_vtable!(
    AugurEnvVtable,
    "env",
    [destroy, spec, reset, step, step_batch, set_goal, get_goal, get_state, set_state, render_text]
);

/// The first non-finite value of `xs`, as "[i] = NaN".
pub(crate) fn first_non_finite(xs: &[f32]) -> Option<String> {
    xs.iter().position(|v| !v.is_finite()).map(|i| format!("[{i}] = {}", xs[i]))
}

impl EnvInstance {
    /// Creates an instance of `factory` with a JSON config object (`{}` for defaults) and reads
    /// its spec. Isolated factories create it in their plugin process.
    pub fn create(factory: &EnvFactory, config: &Value) -> Result<Self, CallError> {
        let target = format!("env '{}' ({})", factory.id, factory.path.display());
        let site = Site { name: SiteName::of(&factory.id, &factory.path), ..Site::default() };
        let config = serde_json::to_string(config).expect("a JSON value serialises");
        let bad = |function: &'static str, message: String| CallError {
            target: target.clone(),
            function,
            status: AugurStatus::ERROR,
            message,
        };
        let (backend, spec) = match &factory.handle {
            FactoryHandle::Isolated(plugin) => {
                let (ch, text) = create_remote(plugin, 0, &target, &site, &factory.id, &config)?;
                let spec = EnvSpec::parse(&text).map_err(|e| bad("spec", e))?;
                (Backend::Remote(ch), spec)
            }
            FactoryHandle::Local(ptr) => {
                let f = ptr.0;
                // SAFETY: `f` is an entry of at least the 1.0 size in a never-unloaded plugin (checked at load), and
                // `create` lies in the 1.0 layout; read alone, as an older entry is shorter than the struct.
                let create = unsafe { core::ptr::addr_of!((*f).create).read() };
                // SAFETY: `create` was checked non-null at load and is [thread-safe]; `config`, the out pointers and
                // `err` outlive the call.
                let (inst, vt) = create_checked::<AugurEnvVtable>(&target, |inst, vt, err| unsafe {
                    create(f, AugurStr::from_str(&config), inst, vt, err)
                })?;
                let mut out = VecWriter::new();
                // SAFETY: `inst` is a fresh instance of `vt`, used only on this thread; `out` and `err` outlive the call.
                let spec_result = checked(&target, "spec", |err| unsafe { (vt.spec)(inst, &out.as_abi(), err) });
                let spec = spec_result.and_then(|()| {
                    let text = String::from_utf8_lossy(&out.buf);
                    EnvSpec::parse(&text).map_err(|e| bad("spec", e))
                });
                match spec {
                    Ok(spec) => (Backend::Local { inst, vt }, spec),
                    Err(e) => {
                        // SAFETY: `inst` was never wrapped in `Self`, so this is its one and only destroy.
                        unsafe { (vt.destroy)(inst) };
                        return Err(e);
                    }
                }
            }
        };
        Ok(Self { backend, spec, target, health: Health::default(), info: VecWriter::new(), site })
    }

    /// True when the instance runs in an isolated plugin process.
    pub fn is_isolated(&self) -> bool {
        self.backend.is_remote()
    }

    /// The info JSON the plugin wrote in the last `reset` or `step`, unparsed.
    pub(crate) fn last_info_raw(&self) -> &[u8] {
        &self.info.buf
    }

    /// Runs a request on the remote instance and decodes its answer with `read`.
    fn remote<T>(
        &mut self,
        function: &'static str,
        request: Frame,
        read: impl FnOnce(&mut Fields) -> Result<T, String>,
    ) -> Result<T, CallError> {
        let r = self.backend.remote(&self.target, &self.site, function, request, read);
        self.health.observe(r)
    }

    /// An error for a non-finite value an env call produced.
    fn non_finite(&self, function: &'static str, what: &str, at: String) -> CallError {
        CallError {
            target: self.target.clone(),
            function,
            status: AugurStatus::ERROR,
            message: format!(
                "{}.{function} returned a non-finite {what} {at} {}; the env plugin produced it",
                self.site.name.id,
                self.site.at(function)
            ),
        }
    }

    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// `env 'id' (file)`, for messages.
    pub fn target(&self) -> &str {
        &self.target
    }

    /// True after a panic: every call but drop fails.
    pub fn is_unusable(&self) -> bool {
        self.health.is_broken()
    }

    fn invalid(&self, function: &'static str, message: String) -> CallError {
        CallError { target: self.target.clone(), function, status: AugurStatus::INVALID_ARGUMENT, message }
    }

    fn expect_len(&self, function: &'static str, what: &str, got: usize, want: usize) -> Result<(), CallError> {
        if got == want {
            Ok(())
        } else {
            Err(self.invalid(function, format!("{what} has {got} values, the spec says {want}")))
        }
    }

    /// Starts an episode; `options` is a JSON object or null.
    pub fn reset(&mut self, seed: u64, options: &Value) -> Result<(Vec<f32>, Value), CallError> {
        let mut obs = vec![0.0; self.spec.observation.dim];
        let info = self.reset_into(seed, options, &mut obs)?;
        Ok((obs, info))
    }

    pub fn reset_into(&mut self, seed: u64, options: &Value, obs: &mut [f32]) -> Result<Value, CallError> {
        self.expect_len("reset", "observation buffer", obs.len(), self.spec.observation.dim)?;
        let options = if options.is_null() { String::new() } else { options.to_string() };
        self.health.check(&self.target, "reset")?;
        self.site.episode += 1;
        self.site.step = 0;
        self.info.clear();
        match self.backend {
            Backend::Local { inst, vt } => {
                let info = self.info.as_abi();
                // SAFETY: `inst` belongs to `vt` and `&mut self` excludes concurrent calls; `options`, `obs` (length
                // checked against the spec), `self.info` (behind `info`) and `err` outlive the call.
                let r = checked(&self.target, "reset", |err| unsafe {
                    (vt.reset)(inst, seed, AugurStr::from_str(&options), AugurF32Mut::from_slice(obs), &info, err)
                });
                self.health.observe(r)?;
            }
            Backend::Remote(_) => {
                let req = Frame::new(tag::RESET).u64(seed).str(&options);
                let info = self.remote("reset", req, |f| {
                    f.f32s_into(obs)?;
                    f.str()
                })?;
                self.info.buf = info.into_bytes();
            }
        }
        if let Some(at) = first_non_finite(obs) {
            return Err(self.non_finite("reset", "observation value", at));
        }
        parse_info(&self.target, "reset", &mut self.info)
    }

    /// The hot path: steps without parsing info. Use [`EnvInstance::step`] for the info object.
    pub fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOutcome, CallError> {
        self.expect_len("step", "action", action.len(), self.spec.action.dim)?;
        self.expect_len("step", "observation buffer", obs.len(), self.spec.observation.dim)?;
        self.step_raw(action, obs, false, false)
    }

    /// Steps without the host's size checks, for the validator (which probes the plugin's own
    /// checks). `obs` must still be a valid buffer of `obs.len()` values.
    pub(crate) unsafe fn step_unchecked(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOutcome, CallError> {
        self.step_raw(action, obs, true, true)
    }

    /// One step. `unchecked`: sizes were not checked against the spec (the validator's probes),
    /// so the plugin's answer is passed on as it is.
    fn step_raw(
        &mut self,
        action: &[f32],
        obs: &mut [f32],
        want_info: bool,
        unchecked: bool,
    ) -> Result<StepOutcome, CallError> {
        self.health.check(&self.target, "step")?;
        self.site.step += 1;
        self.info.clear();
        let outcome = match self.backend {
            Backend::Local { inst, vt } => {
                let mut result = AugurStepResult::default();
                let info = self.info.as_abi();
                // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `action`, `obs`, `result`,
                // `self.info` and `err` outlive the call. The lengths are checked by `step_into`, or are the
                // validator's deliberate probes of the plugin's own checks.
                let r = checked(&self.target, "step", |err| unsafe {
                    (vt.step)(
                        inst,
                        AugurF32View::from_slice(action),
                        AugurF32Mut::from_slice(obs),
                        &mut result,
                        &info,
                        err,
                    )
                });
                self.health.observe(r)?;
                StepOutcome {
                    reward: result.reward,
                    terminated: result.terminated != 0,
                    truncated: result.truncated != 0,
                }
            }
            Backend::Remote(_) => {
                let req =
                    Frame::new(tag::STEP).f32s(action).u64(obs.len() as u64).u8(want_info as u8).u8(unchecked as u8);
                let (outcome, info) = self.remote("step", req, |f| decode_step(f, obs))?;
                self.info.buf = info.into_bytes();
                outcome
            }
        };
        if !unchecked {
            if let Some(at) = first_non_finite(obs) {
                return Err(self.non_finite("step", "observation value", at));
            }
            if !outcome.reward.is_finite() {
                return Err(self.non_finite("step", "reward", format!("({})", outcome.reward)));
            }
        }
        Ok(outcome)
    }

    pub fn step(&mut self, action: &[f32]) -> Result<Transition, CallError> {
        let mut observation = vec![0.0; self.spec.observation.dim];
        self.expect_len("step", "action", action.len(), self.spec.action.dim)?;
        let s = self.step_raw(action, &mut observation, true, false)?;
        let info = parse_info(&self.target, "step", &mut self.info)?;
        Ok(Transition { observation, reward: s.reward, terminated: s.terminated, truncated: s.truncated, info })
    }

    /// Steps all `envs` at once through the plugin's batched entry point (isolated instances
    /// step one after another in their process). All must come from the same factory; `actions`
    /// and `obs` are concatenated per instance.
    pub fn step_batch(
        envs: &mut [EnvInstance],
        actions: &[f32],
        obs: &mut [f32],
        results: &mut [StepOutcome],
    ) -> Result<(), CallError> {
        let Some(first) = envs.first() else { return Ok(()) };
        let target = first.target.clone();
        let invalid = |m: String| CallError {
            target: target.clone(),
            function: "step_batch",
            status: AugurStatus::INVALID_ARGUMENT,
            message: m,
        };
        let same_factory = match first.backend {
            Backend::Local { vt, .. } => {
                envs.iter().all(|e| matches!(e.backend, Backend::Local { vt: v, .. } if std::ptr::eq(v, vt)))
            }
            Backend::Remote(_) => envs.iter().all(|e| e.is_isolated() && e.target == target),
        };
        if !same_factory {
            return Err(invalid("all instances of a batch must come from the same factory".into()));
        }
        let (ad, od) = (first.spec.action.dim, first.spec.observation.dim);
        // One factory can still make instances of different dims (its config sets them), and the
        // buffers below are sized by the first instance's.
        if let Some((i, e)) =
            envs.iter().enumerate().find(|(_, e)| e.spec.action.dim != ad || e.spec.observation.dim != od)
        {
            return Err(invalid(format!(
                "instance {i} of the batch has action/observation dims {}/{}, instance 0 has {ad}/{od}: a batch \
                 needs instances of one shape",
                e.spec.action.dim, e.spec.observation.dim
            )));
        }
        let n = envs.len();
        if actions.len() != n * ad || obs.len() != n * od || results.len() != n {
            return Err(invalid(format!(
                "batch of {n}: need {} actions, {} observation values and {n} results; got {}, {}, {}",
                n * ad,
                n * od,
                actions.len(),
                obs.len(),
                results.len()
            )));
        }
        let Backend::Local { vt, .. } = first.backend else {
            return Self::step_batch_remote(envs, actions, obs, results);
        };
        for e in envs.iter_mut() {
            e.health.check(&e.target, "step_batch")?;
            e.site.step += 1;
        }
        let insts: Vec<AugurInstance> = envs
            .iter()
            .map(|e| match e.backend {
                Backend::Local { inst, .. } => inst,
                Backend::Remote(_) => unreachable!("checked: all local"),
            })
            .collect();
        let mut raw = vec![AugurStepResult::default(); n];
        // SAFETY: the instances are distinct (each `EnvInstance` owns its own; `envs` is `&mut`) and share `vt`; the
        // buffers have n x the dims every instance shares (checked above) and, with `insts` and `err`, outlive the call.
        let r = checked(&target, "step_batch", |err| unsafe {
            (vt.step_batch)(
                insts.as_ptr(),
                n,
                AugurF32View::from_slice(actions),
                AugurF32Mut::from_slice(obs),
                raw.as_mut_ptr(),
                err,
            )
        });
        if let Err(e) = r {
            // Which instance panicked is not known from the status alone; retire them all.
            if e.is_panic() {
                for env in envs.iter_mut() {
                    let _ = env.health.observe::<()>(Err(e.clone()));
                }
            }
            return Err(e);
        }
        for (i, (o, r)) in results.iter_mut().zip(&raw).enumerate() {
            *o = StepOutcome { reward: r.reward, terminated: r.terminated != 0, truncated: r.truncated != 0 };
            if let Some(at) = first_non_finite(&obs[i * od..(i + 1) * od]) {
                return Err(envs[i].non_finite("step_batch", &format!("observation value of instance {i}"), at));
            }
            if !o.reward.is_finite() {
                return Err(envs[i].non_finite(
                    "step_batch",
                    &format!("reward of instance {i}"),
                    format!("({})", o.reward),
                ));
            }
        }
        Ok(())
    }

    /// Isolated batch: every request is sent before any answer is read, so the instances step
    /// at the same time (one thread per instance in the plugin process). Every sent request is
    /// answered before returning, so the channels stay in step even when one fails. Faults name
    /// `step`, the call each plugin process ran.
    fn step_batch_remote(
        envs: &mut [EnvInstance],
        actions: &[f32],
        obs: &mut [f32],
        results: &mut [StepOutcome],
    ) -> Result<(), CallError> {
        let (ad, od) = (envs[0].spec.action.dim, envs[0].spec.observation.dim);
        let mut first_error = None;
        let mut sent = vec![false; envs.len()];
        for (i, env) in envs.iter_mut().enumerate() {
            if let Err(e) = env.health.check(&env.target, "step") {
                first_error.get_or_insert(e);
                continue;
            }
            env.site.step += 1;
            let req = Frame::new(tag::STEP).f32s(&actions[i * ad..(i + 1) * ad]).u64(od as u64).u8(0).u8(0);
            let Backend::Remote(ch) = &mut env.backend else { unreachable!("checked: all remote") };
            match ch.send(req) {
                Ok(()) => sent[i] = true,
                Err(e) => {
                    let e = remote_error(&env.target, &env.site, "step", e);
                    first_error.get_or_insert(env.health.observe::<()>(Err(e)).unwrap_err());
                }
            }
        }
        for (i, env) in envs.iter_mut().enumerate() {
            if !sent[i] {
                continue;
            }
            let o = &mut obs[i * od..(i + 1) * od];
            let Backend::Remote(ch) = &mut env.backend else { unreachable!("checked: all remote") };
            let r = match ch.receive() {
                Ok(mut f) => decode_step(&mut f, o).map(|(outcome, _)| outcome).map_err(|m| CallError {
                    target: env.target.clone(),
                    function: "step",
                    status: AugurStatus::ERROR,
                    message: format!("malformed answer from the plugin process: {m}"),
                }),
                Err(e) => Err(remote_error(&env.target, &env.site, "step", e)),
            };
            match env.health.observe(r) {
                Ok(outcome) => {
                    results[i] = outcome;
                    if let Some(at) = first_non_finite(o) {
                        first_error.get_or_insert(env.non_finite("step", "observation value", at));
                    } else if !outcome.reward.is_finite() {
                        first_error.get_or_insert(env.non_finite("step", "reward", format!("({})", outcome.reward)));
                    }
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    pub fn set_goal(&mut self, goal: &[f32]) -> Result<(), CallError> {
        self.expect_len("set_goal", "goal", goal.len(), self.spec.goal.dim)?;
        self.health.check(&self.target, "set_goal")?;
        let Backend::Local { inst, vt } = self.backend else {
            return self.remote("set_goal", Frame::new(tag::SET_GOAL).f32s(goal), |_| Ok(()));
        };
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `goal` (length checked) and `err`
        // outlive the call.
        let r = checked(&self.target, "set_goal", |err| unsafe {
            (vt.set_goal)(inst, AugurF32View::from_slice(goal), err)
        });
        self.health.observe(r)
    }

    pub fn goal(&mut self) -> Result<Vec<f32>, CallError> {
        self.health.check(&self.target, "get_goal")?;
        let mut goal = vec![0.0; self.spec.goal.dim];
        match self.backend {
            Backend::Local { inst, vt } => {
                // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `goal` has the spec's goal
                // dim and, with `err`, outlives the call.
                let r = checked(&self.target, "get_goal", |err| unsafe {
                    (vt.get_goal)(inst, AugurF32Mut::from_slice(&mut goal), err)
                });
                self.health.observe(r)?;
            }
            Backend::Remote(_) => self.remote("get_goal", Frame::new(tag::GET_GOAL), |f| f.f32s_into(&mut goal))?,
        }
        if let Some(at) = first_non_finite(&goal) {
            return Err(self.non_finite("get_goal", "goal value", at));
        }
        Ok(goal)
    }

    /// The full simulator state, for step-back and replay.
    pub fn state(&mut self) -> Result<Vec<u8>, CallError> {
        self.health.check(&self.target, "get_state")?;
        let Backend::Local { inst, vt } = self.backend else {
            return self.remote("get_state", Frame::new(tag::GET_STATE), |f| Ok(f.bytes()?.to_vec()));
        };
        let mut out = VecWriter::new();
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `out` and `err` outlive the call.
        let r = checked(&self.target, "get_state", |err| unsafe { (vt.get_state)(inst, &out.as_abi(), err) });
        self.health.observe(r)?;
        Ok(out.buf)
    }

    pub fn set_state(&mut self, state: &[u8]) -> Result<(), CallError> {
        self.health.check(&self.target, "set_state")?;
        let Backend::Local { inst, vt } = self.backend else {
            return self.remote("set_state", Frame::new(tag::SET_STATE).bytes(state), |_| Ok(()));
        };
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `state` and `err` outlive the call.
        let r = checked(&self.target, "set_state", |err| unsafe {
            (vt.set_state)(inst, AugurBytes::from_slice(state), err)
        });
        self.health.observe(r)
    }

    /// A text picture of at most `rows` × `cols`, with `overlay` drawn over it.
    pub fn render_text(&mut self, cols: u32, rows: u32, overlay: &[AugurOverlayPoint]) -> Result<String, CallError> {
        self.health.check(&self.target, "render_text")?;
        let Backend::Local { inst, vt } = self.backend else {
            let mut req = Frame::new(tag::RENDER_TEXT).u32(cols).u32(rows).u32(overlay.len() as u32);
            for p in overlay {
                req = req.f64(p.x as f64).f64(p.y as f64).f64(p.z as f64).u32(p.kind.0);
            }
            return self.remote("render_text", req, |f| f.str());
        };
        let mut out = VecWriter::new();
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `overlay`, `out` and `err` outlive
        // the call.
        let r = checked(&self.target, "render_text", |err| unsafe {
            (vt.render_text)(inst, cols, rows, overlay.as_ptr(), overlay.len(), &out.as_abi(), err)
        });
        self.health.observe(r)?;
        Ok(out.into_string_lossy())
    }
}

/// A step's answer from the plugin process: the observation (into `obs`), the scalars, the info text.
fn decode_step(f: &mut Fields, obs: &mut [f32]) -> Result<(StepOutcome, String), String> {
    f.f32s_into(obs)?;
    let outcome = StepOutcome { reward: f.f64()?, terminated: f.u8()? != 0, truncated: f.u8()? != 0 };
    Ok((outcome, f.str()?))
}

/// Creates an instance in an isolated plugin process (`kind` 0: env, 1: model) and returns its
/// channel with the spec or description JSON the plugin wrote.
pub(crate) fn create_remote(
    plugin: &super::isolation::IsolatedPlugin,
    kind: u8,
    target: &str,
    site: &dyn FaultSite,
    id: &str,
    config: &str,
) -> Result<(super::isolation::Channel, String), CallError> {
    let bad =
        |message: String| CallError { target: target.into(), function: "create", status: AugurStatus::ERROR, message };
    let mut ch = plugin.connect().map_err(bad)?;
    let text = match ch.call(Frame::new(tag::CREATE).u8(kind).str(id).str(config)) {
        Ok(mut f) => f.str().map_err(bad)?,
        Err(e) => return Err(remote_error(target, site, "create", e)),
    };
    Ok((ch, text))
}

/// A failed call into an isolated instance as a [`CallError`]. A death or hang reads
/// "gridreach-v0.step crashed (SIGSEGV) in libaugur_gridreach.so at episode 3 step 2".
pub(crate) fn remote_error(target: &str, site: &dyn FaultSite, function: &'static str, e: Failure) -> CallError {
    match e {
        Failure::Status { status, message } => CallError { target: target.into(), function, status, message },
        other => {
            let mut message = format!(
                "{}.{function} {} in {} {}",
                site.name().id,
                other.describe(),
                site.name().file,
                site.at(function)
            );
            if let Some(words) = other.last_words() {
                message.push_str(&format!(" (its last output: {words})"));
            }
            CallError { target: target.into(), function, status: AugurStatus::CRASHED, message }
        }
    }
}

/// Which instance a fault message is about: its id ("gridreach-v0") and the plugin file's name.
#[derive(Clone, Debug, Default)]
pub(crate) struct SiteName {
    pub(crate) id: String,
    pub(crate) file: String,
}

impl SiteName {
    pub(crate) fn of(id: &str, path: &std::path::Path) -> Self {
        Self { id: id.to_string(), file: file_label(path) }
    }
}

/// What a fault message says about where an instance was.
pub(crate) trait FaultSite {
    fn name(&self) -> &SiteName;
    /// The moment, for `function`: "at episode 3 step 2".
    fn at(&self, function: &str) -> String;
}
