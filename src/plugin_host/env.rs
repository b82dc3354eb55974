//! A safe handle to one env instance living in a plugin.

use super::call::{CallError, Health, checked};
use super::loader::EnvFactory;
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
    inst: AugurInstance,
    vt: &'static AugurEnvVtable,
    spec: EnvSpec,
    target: String,
    health: Health,
    info: VecWriter,
}

// SAFETY: the ABI's env functions (destroy too) are [instance]: any thread, never concurrently; every plugin
// call here takes `&mut self` or runs in drop, and the type is not `Sync`.
unsafe impl Send for EnvInstance {}

impl Drop for EnvInstance {
    fn drop(&mut self) {
        // SAFETY: `inst` was created with `vt` and is destroyed exactly once, here (allowed after a panic too).
        unsafe { (self.vt.destroy)(self.inst) };
    }
}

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

impl EnvInstance {
    /// Creates an instance of `factory` with a JSON config object (`{}` for defaults) and reads
    /// its spec.
    pub fn create(factory: &EnvFactory, config: &Value) -> Result<Self, CallError> {
        let target = format!("env '{}' ({})", factory.id, factory.path.display());
        let f = factory.raw.get();
        let config = serde_json::to_string(config).expect("a JSON value serialises");
        let mut inst: AugurInstance = core::ptr::null_mut();
        let mut vt: *const AugurEnvVtable = core::ptr::null();
        // SAFETY: `f` is a factory of a never-unloaded plugin and `create` is [thread-safe]; `config`, the out pointers
        // and `err` outlive the call.
        checked(&target, "create", |err| unsafe {
            (f.create)(f, AugurStr::from_str(&config), &mut inst, &mut vt, err)
        })?;
        let bad = |message: String| CallError {
            target: target.clone(),
            function: "create",
            status: AugurStatus::ERROR,
            message,
        };
        if inst.is_null() || vt.is_null() {
            return Err(bad("create returned OK but a null instance or vtable".into()));
        }
        // SAFETY: non-null (checked above); vtables are plugin-static and plugins are never unloaded, and any ABI 1.x
        // vtable has the 1.0 size (`struct_size` is checked next).
        let vt: &'static AugurEnvVtable = unsafe { &*vt };
        if (vt.struct_size as usize) < core::mem::size_of::<AugurEnvVtable>() {
            // Cannot trust the table enough to call destroy; leak the instance.
            return Err(bad(format!("env vtable struct_size {} is below the ABI 1.0 size", vt.struct_size)));
        }
        let mut out = VecWriter::new();
        // SAFETY: `inst` is a fresh instance of `vt`, used only on this thread; `out` and `err` outlive the call.
        let spec_result = checked(&target, "spec", |err| unsafe { (vt.spec)(inst, &out.as_abi(), err) });
        let spec = spec_result.and_then(|()| {
            let text = String::from_utf8_lossy(&out.buf);
            EnvSpec::parse(&text).map_err(|e| CallError {
                target: target.clone(),
                function: "spec",
                status: AugurStatus::ERROR,
                message: e,
            })
        });
        match spec {
            Ok(spec) => Ok(Self { inst, vt, spec, target, health: Health::default(), info: VecWriter::new() }),
            Err(e) => {
                // SAFETY: `inst` was never wrapped in `Self`, so this is its one and only destroy.
                unsafe { (vt.destroy)(inst) };
                Err(e)
            }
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
        self.info.clear();
        let (inst, vt, info) = (self.inst, self.vt, self.info.as_abi());
        // SAFETY: `inst` belongs to `vt` and `&mut self` excludes concurrent calls; `options`, `obs` (length checked
        // against the spec), `self.info` (behind `info`) and `err` outlive the call.
        let r = checked(&self.target, "reset", |err| unsafe {
            (vt.reset)(inst, seed, AugurStr::from_str(&options), AugurF32Mut::from_slice(obs), &info, err)
        });
        self.health.observe(r)?;
        parse_info(&self.target, "reset", &mut self.info)
    }

    /// The hot path: steps without parsing info. Use [`EnvInstance::step`] for the info object.
    pub fn step_into(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOutcome, CallError> {
        self.expect_len("step", "action", action.len(), self.spec.action.dim)?;
        self.expect_len("step", "observation buffer", obs.len(), self.spec.observation.dim)?;
        // SAFETY: both lengths were just checked against the spec, so the plugin gets exactly the sizes it declared.
        unsafe { self.step_unchecked(action, obs) }
    }

    /// Steps without the host's size checks, for the validator (which probes the plugin's own
    /// checks). `obs` must still be a valid buffer of `obs.len()` values.
    pub(crate) unsafe fn step_unchecked(&mut self, action: &[f32], obs: &mut [f32]) -> Result<StepOutcome, CallError> {
        self.health.check(&self.target, "step")?;
        self.info.clear();
        let mut result = AugurStepResult::default();
        let (inst, vt, info) = (self.inst, self.vt, self.info.as_abi());
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `action`, `obs`, `result`, `self.info`
        // and `err` outlive the call. The lengths are this function's caller's responsibility.
        let r = checked(&self.target, "step", |err| unsafe {
            (vt.step)(inst, AugurF32View::from_slice(action), AugurF32Mut::from_slice(obs), &mut result, &info, err)
        });
        self.health.observe(r)?;
        Ok(StepOutcome { reward: result.reward, terminated: result.terminated != 0, truncated: result.truncated != 0 })
    }

    pub fn step(&mut self, action: &[f32]) -> Result<Transition, CallError> {
        let mut observation = vec![0.0; self.spec.observation.dim];
        let s = self.step_into(action, &mut observation)?;
        let info = parse_info(&self.target, "step", &mut self.info)?;
        Ok(Transition { observation, reward: s.reward, terminated: s.terminated, truncated: s.truncated, info })
    }

    /// Steps all `envs` at once through the plugin's batched entry point. All must come from
    /// the same factory; `actions` and `obs` are concatenated per instance.
    pub fn step_batch(
        envs: &mut [EnvInstance],
        actions: &[f32],
        obs: &mut [f32],
        results: &mut [StepOutcome],
    ) -> Result<(), CallError> {
        let Some(first) = envs.first() else { return Ok(()) };
        let (vt, target) = (first.vt, first.target.clone());
        let invalid = |m: String| CallError {
            target: target.clone(),
            function: "step_batch",
            status: AugurStatus::INVALID_ARGUMENT,
            message: m,
        };
        if envs.iter().any(|e| !std::ptr::eq(e.vt, vt)) {
            return Err(invalid("all instances of a batch must come from the same factory".into()));
        }
        let (ad, od) = (first.spec.action.dim, first.spec.observation.dim);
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
        for e in envs.iter() {
            e.health.check(&e.target, "step_batch")?;
        }
        let insts: Vec<AugurInstance> = envs.iter().map(|e| e.inst).collect();
        let mut raw = vec![AugurStepResult::default(); n];
        // SAFETY: the instances are distinct (each `EnvInstance` owns its own; `envs` is `&mut`) and share `vt`; the
        // buffers have n x the first spec's dims (checked above) and, with `insts` and `err`, outlive the call.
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
        for (o, r) in results.iter_mut().zip(&raw) {
            *o = StepOutcome { reward: r.reward, terminated: r.terminated != 0, truncated: r.truncated != 0 };
        }
        Ok(())
    }

    pub fn set_goal(&mut self, goal: &[f32]) -> Result<(), CallError> {
        self.expect_len("set_goal", "goal", goal.len(), self.spec.goal.dim)?;
        self.health.check(&self.target, "set_goal")?;
        let (inst, vt) = (self.inst, self.vt);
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
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `goal` has the spec's goal dim and,
        // with `err`, outlives the call.
        let r = checked(&self.target, "get_goal", |err| unsafe {
            (vt.get_goal)(inst, AugurF32Mut::from_slice(&mut goal), err)
        });
        self.health.observe(r)?;
        Ok(goal)
    }

    /// The full simulator state, for step-back and replay.
    pub fn state(&mut self) -> Result<Vec<u8>, CallError> {
        self.health.check(&self.target, "get_state")?;
        let mut out = VecWriter::new();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `out` and `err` outlive the call.
        let r = checked(&self.target, "get_state", |err| unsafe { (vt.get_state)(inst, &out.as_abi(), err) });
        self.health.observe(r)?;
        Ok(out.buf)
    }

    pub fn set_state(&mut self, state: &[u8]) -> Result<(), CallError> {
        self.health.check(&self.target, "set_state")?;
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `state` and `err` outlive the call.
        let r = checked(&self.target, "set_state", |err| unsafe {
            (vt.set_state)(inst, AugurBytes::from_slice(state), err)
        });
        self.health.observe(r)
    }

    /// A text picture of at most `rows` × `cols`, with `overlay` drawn over it.
    pub fn render_text(&mut self, cols: u32, rows: u32, overlay: &[AugurOverlayPoint]) -> Result<String, CallError> {
        self.health.check(&self.target, "render_text")?;
        let mut out = VecWriter::new();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `overlay`, `out` and `err` outlive
        // the call.
        let r = checked(&self.target, "render_text", |err| unsafe {
            (vt.render_text)(inst, cols, rows, overlay.as_ptr(), overlay.len(), &out.as_abi(), err)
        });
        self.health.observe(r)?;
        Ok(out.into_string_lossy())
    }
}
