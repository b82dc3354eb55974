//! A small safe client over a plugin's raw ABI, for plugin authors' own tests: it drives the
//! exported entry point exactly as the host does (factories, vtables, writers, status codes),
//! without loading a shared library. The host's full handles live in the `augur` crate.

use crate::abi::*;
use crate::buffers::VecWriter;
use crate::spec::EnvSpec;

/// A non-OK status and the plugin's message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Failure {
    pub status: AugurStatus,
    pub message: String,
}

fn call(f: impl FnOnce(*const AugurWriter) -> AugurStatus) -> Result<(), Failure> {
    let mut err = VecWriter::new();
    let w = err.as_abi();
    let status = f(&w);
    if status == AugurStatus::OK { Ok(()) } else { Err(Failure { status, message: err.into_string_lossy() }) }
}

/// The env factory ids the entry point offers, in order.
/// Empty when the entry point returns no descriptor or an empty table.
pub fn env_ids(entry: AugurEntryFn) -> Vec<String> {
    let Ok(d) = descriptor(entry) else { return vec![] };
    // SAFETY: `descriptor` checked the table is non-null when the count is not 0; it holds `env_factory_count`
    // 'static factories of this SDK's layout with 'static id strings.
    (0..d.env_factory_count).map(|i| unsafe { (*d.env_factories.add(i)).id.to_string_lossy() }).collect()
}

/// The entry point's descriptor, refused when null (the SDK returns null if building the plugin's
/// registration panicked) or when a non-empty env table is null.
fn descriptor(entry: AugurEntryFn) -> Result<&'static AugurPluginDescriptor, Failure> {
    let refuse = |m: &str| Failure { status: AugurStatus::ERROR, message: m.into() };
    // SAFETY: `entry` is a plugin's `augur_plugin_entry` ([thread-safe], no side effects); it returns null or a
    // pointer to a 'static descriptor.
    let d = unsafe { entry() };
    if d.is_null() {
        return Err(refuse("the entry point returned no descriptor"));
    }
    // SAFETY: non-null (checked above) and 'static, of this SDK's layout.
    let d = unsafe { &*d };
    if d.env_factory_count > 0 && d.env_factories.is_null() {
        return Err(refuse("the descriptor has env factories but a null table"));
    }
    Ok(d)
}

/// One env instance created through the raw factory; destroyed on drop.
pub struct EnvClient {
    inst: AugurInstance,
    vt: &'static AugurEnvVtable,
    pub spec: EnvSpec,
}

impl EnvClient {
    /// Creates env `id` from the plugin's entry point with a JSON config string.
    pub fn create(entry: AugurEntryFn, id: &str, config: &str) -> Result<Self, Failure> {
        let d = descriptor(entry)?;
        // SAFETY: the table is non-null when the count is not 0 (checked by `descriptor`) and holds
        // `env_factory_count` 'static factories (same struct layout as this SDK's), each with a 'static id string.
        let factory = (0..d.env_factory_count)
            .map(|i| unsafe { &*d.env_factories.add(i) })
            .find(|f| unsafe { f.id.as_bytes() } == id.as_bytes())
            .ok_or_else(|| Failure { status: AugurStatus::INVALID_ARGUMENT, message: format!("no factory '{id}'") })?;
        let mut inst: AugurInstance = core::ptr::null_mut();
        let mut vt: *const AugurEnvVtable = core::ptr::null();
        // SAFETY: `factory` is one of the plugin's 'static factories and `create` is [thread-safe]; the config string,
        // the out pointers and the error writer all outlive the call.
        call(|e| unsafe { (factory.create)(factory, AugurStr::from_str(config), &mut inst, &mut vt, e) })?;
        if vt.is_null() || inst.is_null() {
            return Err(Failure {
                status: AugurStatus::ERROR,
                message: format!(
                    "'{id}' create returned OK but a null {}",
                    if vt.is_null() { "vtable" } else { "instance" }
                ),
            });
        }
        // SAFETY: `create` returned OK with a non-null vtable (checked above), which the ABI makes 'static.
        let vt: &'static AugurEnvVtable = unsafe { &*vt };
        let mut out = VecWriter::new();
        let w = out.as_abi();
        // SAFETY: `inst` was just created with `vt`; `w` writes into `out`, and both outlive the call.
        call(|e| unsafe { (vt.spec)(inst, &w, e) })?;
        let spec =
            EnvSpec::parse(&out.into_string_lossy()).map_err(|m| Failure { status: AugurStatus::ERROR, message: m })?;
        Ok(Self { inst, vt, spec })
    }

    /// Returns the first observation and the info JSON text.
    pub fn reset(&mut self, seed: u64, options: &str) -> Result<(Vec<f32>, String), Failure> {
        let mut obs = vec![0.0; self.spec.observation.dim];
        let mut info = VecWriter::new();
        let iw = info.as_abi();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt` and `&mut self` rules out concurrent calls ([instance]); `options`, `obs`,
        // `info` (behind `iw`) and the error writer outlive the call.
        call(|e| unsafe {
            (vt.reset)(inst, seed, AugurStr::from_str(options), AugurF32Mut::from_slice(&mut obs), &iw, e)
        })?;
        Ok((obs, info.into_string_lossy()))
    }

    /// Returns the next observation, the step scalars and the info JSON text (often empty).
    pub fn step(&mut self, action: &[f32]) -> Result<(Vec<f32>, AugurStepResult, String), Failure> {
        let mut obs = vec![0.0; self.spec.observation.dim];
        let mut res = AugurStepResult::default();
        let mut info = VecWriter::new();
        let iw = info.as_abi();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` rules out concurrent calls; `action`, `obs`, `res`, `info` and
        // the error writer outlive the call.
        call(|e| unsafe {
            (vt.step)(inst, AugurF32View::from_slice(action), AugurF32Mut::from_slice(&mut obs), &mut res, &iw, e)
        })?;
        Ok((obs, res, info.into_string_lossy()))
    }

    pub fn state(&mut self) -> Result<Vec<u8>, Failure> {
        let mut out = VecWriter::new();
        let w = out.as_abi();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` rules out concurrent calls; `out` (behind `w`) outlives the call.
        call(|e| unsafe { (vt.get_state)(inst, &w, e) })?;
        Ok(out.buf)
    }

    pub fn set_state(&mut self, state: &[u8]) -> Result<(), Failure> {
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` rules out concurrent calls; `state` outlives the call.
        call(|e| unsafe { (vt.set_state)(inst, AugurBytes::from_slice(state), e) })
    }

    pub fn render(&mut self, cols: u32, rows: u32, overlay: &[AugurOverlayPoint]) -> Result<String, Failure> {
        let mut out = VecWriter::new();
        let w = out.as_abi();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` rules out concurrent calls; `overlay` and `out` outlive the call.
        call(|e| unsafe { (vt.render_text)(inst, cols, rows, overlay.as_ptr(), overlay.len(), &w, e) })?;
        Ok(out.into_string_lossy())
    }

    /// Steps `envs` together through `step_batch` (all from one factory).
    pub fn step_batch(envs: &mut [EnvClient], actions: &[f32]) -> Result<(Vec<f32>, Vec<AugurStepResult>), Failure> {
        let n = envs.len();
        let od = envs.first().map_or(0, |e| e.spec.observation.dim);
        let mut obs = vec![0.0; n * od];
        let mut res = vec![AugurStepResult::default(); n];
        let insts: Vec<AugurInstance> = envs.iter().map(|e| e.inst).collect();
        let vt = envs.first().map(|e| e.vt);
        if let Some(vt) = vt {
            // SAFETY: the instances are distinct (one per `EnvClient` of a `&mut` slice) and, as documented, share `vt`
            // (not checked); `insts`, `actions`, `obs` and `res` outlive the call, whose sizes the plugin checks.
            call(|e| unsafe {
                (vt.step_batch)(
                    insts.as_ptr(),
                    n,
                    AugurF32View::from_slice(actions),
                    AugurF32Mut::from_slice(&mut obs),
                    res.as_mut_ptr(),
                    e,
                )
            })?;
        }
        Ok((obs, res))
    }
}

impl Drop for EnvClient {
    fn drop(&mut self) {
        // SAFETY: `inst` was created with `vt` and is destroyed exactly once, here; no call can be running.
        unsafe { (self.vt.destroy)(self.inst) };
    }
}

/// Asserts that a `render_text` picture has at most `rows` lines of at most `cols` characters.
pub fn assert_fits(text: &str, cols: usize, rows: usize) {
    let lines: Vec<&str> = if text.is_empty() { vec![] } else { text.split('\n').collect() };
    assert!(lines.len() <= rows, "{} lines for {rows} rows", lines.len());
    for l in &lines {
        assert!(l.chars().count() <= cols, "line {l:?} wider than {cols}");
    }
}
