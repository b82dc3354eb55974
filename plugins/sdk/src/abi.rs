//! The raw C ABI between the augur host and its plugins: `#[repr(C)]` structs, scalars, function
//! pointers and pointer+length views only. `include/augur_plugin.h` is the same ABI for C authors;
//! the host tests (tests/plugins/plugin_loading.rs, tests/plugins/plugin_instances.rs) check that the two agree
//! by building plugins/examples/c-pointmass against the header and loading it.
//!
//! Rules (the conventions of long-lived C plugin ABIs such as CLAP):
//! - **Versioning.** The host refuses a plugin whose `abi_major` differs from its own. Minor
//!   versions only append fields: every struct that can grow starts with `struct_size`, and a
//!   reader never touches a field past `struct_size` (a host reading an older plugin's vtable
//!   treats appended function pointers beyond its `struct_size` as absent).
//! - **No null function pointers.** C authors fill every vtable entry; a function they do not
//!   support returns `UNSUPPORTED`.
//! - **Memory.** The host allocates every output buffer. Strings, JSON and byte streams leave the
//!   plugin through [`AugurWriter`] callbacks, which copy. Whatever a plugin allocates (instances)
//!   it frees in its own `destroy`.
//! - **Panics.** A thunk never unwinds across the boundary; a panic returns
//!   [`AugurStatus::PANIC`] and poisons the instance (only `destroy` is allowed after that).
//! - **Errors.** Every fallible function takes a last `error` writer; on a non-OK status the
//!   plugin writes a human-readable message there.
//! - **Lifetime.** Plugins are never unloaded, so descriptors and vtables are `'static`.
//!
//! Thread tags, as in CLAP: `[thread-safe]` may be called from any thread concurrently;
//! `[instance]` may be called from any thread, but never concurrently on the same instance.

use core::ffi::c_void;

/// ABI major version. A host and a plugin with different majors refuse each other.
pub const AUGUR_ABI_MAJOR: u16 = 1;
/// ABI minor version. Plugins with a minor at most the host's load; newer fields are skipped.
/// 1.1 added the optional demonstrator of an env factory ([`AugurEnvFactory::demonstrator`]) and
/// [`AugurStatus::DIVERGED`]; the JSON documents grew optional fields (`spec::ModelDescription`'s
/// k/L/device/normalisation/aliases/presets, `spec::EnvSpec::training_goal`), which 1.0
/// plugins simply leave out. 1.2 appended the optional [`AugurDemonstratorVtable::relabel`].
pub const AUGUR_ABI_MINOR: u16 = 2;
/// The one symbol every plugin exports: `const AugurPluginDescriptor* augur_plugin_entry(void)`.
pub const AUGUR_ENTRY_SYMBOL: &str = "augur_plugin_entry";

/// Status code returned by every fallible ABI function.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct AugurStatus(pub i32);

impl AugurStatus {
    pub const OK: Self = Self(0);
    /// The call failed; the message went to the error writer. The instance stays usable.
    pub const ERROR: Self = Self(1);
    /// An argument has the wrong size, shape, dtype or content (e.g. a wrong-sized action).
    pub const INVALID_ARGUMENT: Self = Self(2);
    /// The plugin panicked (or crashed internally); the instance is now poisoned.
    pub const PANIC: Self = Self(3);
    /// The instance panicked earlier; only `destroy` may be called.
    pub const POISONED: Self = Self(4);
    /// The instance does not implement this function (e.g. no simulator state).
    pub const UNSUPPORTED: Self = Self(5);
    /// Host-side only, never returned by a plugin: the isolated process running the instance
    /// died or hung during the call, so the instance is gone.
    pub const CRASHED: Self = Self(6);
    /// ABI 1.1, from `train_step`: the step's loss was not finite, so no update was made (the
    /// host reports the run as diverged). The instance stays usable.
    pub const DIVERGED: Self = Self(7);

    pub fn name(self) -> &'static str {
        match self.0 {
            0 => "ok",
            1 => "error",
            2 => "invalid argument",
            3 => "panic",
            4 => "poisoned",
            5 => "unsupported",
            6 => "crashed",
            7 => "diverged",
            _ => "unknown status",
        }
    }
}

/// A borrowed UTF-8 string: not NUL-terminated; `ptr` may be null only when `len` is 0.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurStr {
    pub ptr: *const u8,
    pub len: usize,
}

/// A borrowed byte buffer (simulator state, checkpoint bytes).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurBytes {
    pub ptr: *const u8,
    pub len: usize,
}

/// A borrowed, read-only f32 vector.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurF32View {
    pub ptr: *const f32,
    pub len: usize,
}

/// A host-owned, writable f32 vector the plugin fills (exactly `len` values).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurF32Mut {
    pub ptr: *mut f32,
    pub len: usize,
}

/// A host-owned sink for bytes or UTF-8 text. `write` may be called any number of times; the
/// pieces concatenate. The host copies; the plugin keeps no pointer after the call returns.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurWriter {
    pub ctx: *mut c_void,
    /// [same thread as the call it was passed to] Appends `len` bytes. Borrowed `ptr`.
    pub write: unsafe extern "C" fn(ctx: *mut c_void, ptr: *const u8, len: usize),
}

/// A host-owned byte source (checkpoint loading). Streams may return fewer bytes than asked.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurReader {
    pub ctx: *mut c_void,
    /// [same thread as the call it was passed to] Reads up to `cap` bytes into `buf`; returns
    /// the count, 0 at end of stream, negative on an I/O error.
    pub read: unsafe extern "C" fn(ctx: *mut c_void, buf: *mut u8, cap: usize) -> i64,
}

/// Element type of an [`AugurTensor`].
#[repr(transparent)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AugurDType(pub u32);

impl AugurDType {
    pub const F32: Self = Self(0);
    pub const I64: Self = Self(1);
    /// One byte per element, 0 or 1 (masks).
    pub const BOOL: Self = Self(2);

    pub fn size_of(self) -> Option<usize> {
        match self.0 {
            0 => Some(4),
            1 => Some(8),
            2 => Some(1),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self.0 {
            0 => "f32",
            1 => "i64",
            2 => "bool",
            _ => "unknown",
        }
    }
}

/// A borrowed, contiguous row-major tensor (DLPack-like, without strides).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurTensor {
    pub dtype: AugurDType,
    pub ndim: u32,
    /// `ndim` dimension sizes.
    pub shape: *const i64,
    pub data: *const c_void,
    /// Byte length of `data`; equals product(shape) × dtype size.
    pub byte_len: usize,
}

/// A tensor with a name (a batch field such as `"states"`, or a prediction such as `"future"`).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurNamedTensor {
    pub name: AugurStr,
    pub tensor: AugurTensor,
}

/// A host-owned sink for named tensors (`predict` outputs). The host copies.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurTensorSink {
    pub ctx: *mut c_void,
    /// [same thread as the call it was passed to] Receives one named tensor. Borrowed pointers.
    pub put: unsafe extern "C" fn(ctx: *mut c_void, name: AugurStr, tensor: *const AugurTensor),
}

/// A host-owned sink for scalar metrics (`train_step` outputs such as `"loss"`).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurMetricSink {
    pub ctx: *mut c_void,
    /// [same thread as the call it was passed to] Receives one metric. Borrowed `name`.
    pub put: unsafe extern "C" fn(ctx: *mut c_void, name: AugurStr, value: f64),
}

/// What an overlay point means when an env draws it in `render_text`.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AugurOverlayKind(pub u32);

impl AugurOverlayKind {
    /// A model's predicted future state (e.g. PCDT's decoder output).
    pub const PREDICTED: Self = Self(0);
    /// A position the agent actually visited.
    pub const TRAIL: Self = Self(1);
    /// A goal.
    pub const GOAL: Self = Self(2);
    /// A user cursor (e.g. picking a goal on the maze).
    pub const CURSOR: Self = Self(3);
}

/// A point, in the env's world frame, to draw over `render_text` output.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AugurOverlayPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub kind: AugurOverlayKind,
}

/// Result scalars of one env step; the observation goes to a separate buffer.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AugurStepResult {
    pub reward: f64,
    /// 1 when the MDP reached a terminal state (e.g. the goal), else 0.
    pub terminated: u8,
    /// 1 when the episode was cut off (time limit), else 0.
    pub truncated: u8,
}

/// Opaque plugin-owned instance pointer.
pub type AugurInstance = *mut c_void;

/// The functions of an environment instance.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurEnvVtable {
    pub struct_size: u32,
    /// [instance] Frees the instance. Allowed once, also after a panic.
    pub destroy: unsafe extern "C" fn(env: AugurInstance),
    /// [instance] Writes the spec JSON (see `spec::EnvSpec`) to `out`.
    pub spec:
        unsafe extern "C" fn(env: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Starts an episode: seeds the env's RNG, writes the first observation to
    /// `obs_out` (length = observation dim) and an info JSON object to `info`. `options` is a
    /// JSON object, or empty for none.
    pub reset: unsafe extern "C" fn(
        env: AugurInstance,
        seed: u64,
        options: AugurStr,
        obs_out: AugurF32Mut,
        info: *const AugurWriter,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] Applies `action` (length = action dim, else INVALID_ARGUMENT), writes the next
    /// observation to `obs_out`, the scalars to `result`, an info JSON object to `info`.
    pub step: unsafe extern "C" fn(
        env: AugurInstance,
        action: AugurF32View,
        obs_out: AugurF32Mut,
        result: *mut AugurStepResult,
        info: *const AugurWriter,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [each instance; all distinct, one shape] Steps `count` distinct instances of this same
    /// vtable and the same dims at once (e.g. in parallel): `envs[i]` takes `actions[i*act_dim..]`, writes
    /// `obs_out[i*obs_dim..]` and `results[i]`. No info JSON. Sizes are checked before any
    /// instance steps; an error while stepping instance i leaves instances before i stepped
    /// (the message names i).
    pub step_batch: unsafe extern "C" fn(
        envs: *const AugurInstance,
        count: usize,
        actions: AugurF32View,
        obs_out: AugurF32Mut,
        results: *mut AugurStepResult,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] Sets the goal the episode is judged against (length = goal dim).
    pub set_goal:
        unsafe extern "C" fn(env: AugurInstance, goal: AugurF32View, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Writes the current goal to `goal_out` (length = goal dim).
    pub get_goal:
        unsafe extern "C" fn(env: AugurInstance, goal_out: AugurF32Mut, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Writes the full state (simulator, goal, step count, RNG) as opaque bytes, such
    /// that `set_state` of those bytes makes later steps bit-identical.
    pub get_state:
        unsafe extern "C" fn(env: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Restores bytes from `get_state` of an instance of the same factory and config.
    pub set_state:
        unsafe extern "C" fn(env: AugurInstance, state: AugurBytes, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Writes a text picture of at most `rows` lines of at most `cols` characters
    /// (UTF-8, lines separated by '\n'), drawing `overlay` points over the scene.
    pub render_text: unsafe extern "C" fn(
        env: AugurInstance,
        cols: u32,
        rows: u32,
        overlay: *const AugurOverlayPoint,
        overlay_len: usize,
        out: *const AugurWriter,
        error: *const AugurWriter,
    ) -> AugurStatus,
}

/// The functions of a model instance.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurModelVtable {
    pub struct_size: u32,
    /// [instance] Frees the instance. Allowed once, also after a panic.
    pub destroy: unsafe extern "C" fn(model: AugurInstance),
    /// [instance] Writes the description JSON (see `spec::ModelDescription`): training phases,
    /// the batch fields each needs, the context fields `act`/`predict` need.
    pub describe:
        unsafe extern "C" fn(model: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus,
    /// [instance] One optimisation step of `phase` on the batch `fields[0..count]`; reports
    /// scalar metrics (at least `"loss"`) to `metrics`.
    pub train_step: unsafe extern "C" fn(
        model: AugurInstance,
        phase: AugurStr,
        fields: *const AugurNamedTensor,
        count: usize,
        metrics: *const AugurMetricSink,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] Actions for a batch of N contexts (leading dim N in every field), written to
    /// `actions_out` (length N × action dim).
    pub act: unsafe extern "C" fn(
        model: AugurInstance,
        fields: *const AugurNamedTensor,
        count: usize,
        actions_out: AugurF32Mut,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] Named output tensors for the contexts (e.g. `"future_states"`, `"latents"`).
    pub predict: unsafe extern "C" fn(
        model: AugurInstance,
        fields: *const AugurNamedTensor,
        count: usize,
        out: *const AugurTensorSink,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] Writes weights and training state as a byte stream.
    pub save:
        unsafe extern "C" fn(model: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Reads a stream written by `save` of a model of the same factory and config.
    pub load:
        unsafe extern "C" fn(model: AugurInstance, input: *const AugurReader, error: *const AugurWriter) -> AugurStatus,
}

/// Bits of the `flags_out` word of [`AugurDemonstratorVtable::observe`].
pub const AUGUR_DEMO_NEW_GOAL: u32 = 1;
/// The demonstrator is done with the episode: the host ends it on this step (as a timeout).
pub const AUGUR_DEMO_EPISODE_OVER: u32 = 2;

/// The functions of a scripted demonstrator instance (ABI 1.1): one collection's worth of
/// episodes in one env. The host owns the collection loop, the env and the file; the
/// demonstrator plans each episode and picks each action. Call order per episode: `plan`, (the
/// host resets the env), `begin`, then `act` and `observe` once per step, then `end_episode`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurDemonstratorVtable {
    pub struct_size: u32,
    /// [instance] Frees the instance. Allowed once, also after a panic.
    pub destroy: unsafe extern "C" fn(demo: AugurInstance),
    /// [instance] Writes the info JSON (see `spec::DemonstratorInfo`: kinds, reset options,
    /// extra infos, defaults, relabel rule, since 1.2 the relabel source) to `out`. The host
    /// reads it once, after `create`.
    pub describe:
        unsafe extern "C" fn(demo: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus,
    /// [instance] Plans episode `index` of about `planned`: writes the plan JSON (see
    /// `spec::EpisodePlan`: the episode kind and reset options) to `out`.
    pub plan: unsafe extern "C" fn(
        demo: AugurInstance,
        index: u64,
        planned: u64,
        out: *const AugurWriter,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] The env was reset: its first observation (as the policy sees it, i.e. with the
    /// host's observation noise), its goal, and the reset's info JSON (borrowed).
    pub begin: unsafe extern "C" fn(
        demo: AugurInstance,
        obs: AugurF32View,
        goal: AugurF32View,
        info: AugurStr,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] The action for step `step` (0-based) of observation `obs` (as the policy sees
    /// it; `clean_obs` without noise) into `action_out` (action dim; the host clips it to the
    /// action box), and the step's extra infos into `extras_out` (the widths of the info's
    /// `extra_infos`, concatenated; pre-zeroed).
    pub act: unsafe extern "C" fn(
        demo: AugurInstance,
        obs: AugurF32View,
        clean_obs: AugurF32View,
        step: u64,
        action_out: AugurF32Mut,
        extras_out: AugurF32Mut,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] After each step: the next observation (as the policy sees it) and whether the
    /// episode ends on this step (`ended` = 1). Sets `AUGUR_DEMO_NEW_GOAL` in `*flags_out` after
    /// writing a new goal (goal dim) to `goal_out` (the host sets it on the env; ignored when
    /// the episode ended), `AUGUR_DEMO_EPISODE_OVER` when done with the episode.
    pub observe: unsafe extern "C" fn(
        demo: AugurInstance,
        next_obs: AugurF32View,
        ended: u8,
        goal_out: AugurF32Mut,
        flags_out: *mut u32,
        error: *const AugurWriter,
    ) -> AugurStatus,
    /// [instance] The episode ended: `*success_out` = 1 succeeded, 0 failed, -1 the host's
    /// rule (some step had reward > 0 or `info.success`).
    pub end_episode:
        unsafe extern "C" fn(demo: AugurInstance, success_out: *mut i32, error: *const AugurWriter) -> AugurStatus,
    /// [instance] ABI 1.2, optional (null, or past `struct_size`; called only when the info's
    /// `relabel_source` is set, outside any episode): rewrites one episode of a file of
    /// `relabel_source` as this variant's, in the host-owned [`AugurRelabelEpisode`].
    pub relabel: Option<
        unsafe extern "C" fn(
            demo: AugurInstance,
            episode: *mut AugurRelabelEpisode,
            error: *const AugurWriter,
        ) -> AugurStatus,
    >,
}

/// One episode lent to [`AugurDemonstratorVtable::relabel`] (ABI 1.2), row-major arrays of
/// `rows` rows, all host-owned: the plugin rewrites the first four in place and fills the rest.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AugurRelabelEpisode {
    pub rows: u64,
    /// rows × observation dim: as recorded, then this variant's.
    pub obs: AugurF32Mut,
    pub next_obs: AugurF32Mut,
    /// rows × goal dim (`infos/goal`).
    pub goals: AugurF32Mut,
    /// rows × the extra infos' total width, in `extra_infos` order.
    pub extras: AugurF32Mut,
    /// rows each: this variant's rewards and terminals (0 or 1).
    pub rewards: AugurF32Mut,
    pub terminals: AugurF32Mut,
    /// In: the source's episode kind; out: this variant's.
    pub kind: u32,
    /// Out: the steps kept (1..=rows: the episode ends there).
    pub rows_kept: u64,
    /// Out: 1 succeeded, 0 failed, -1 the host's rule (as `end_episode`).
    pub success: i32,
}

/// The size of an ABI 1.1 demonstrator vtable (before `relabel`).
pub const DEMONSTRATOR_VTABLE_V1_1_SIZE: usize = core::mem::offset_of!(AugurDemonstratorVtable, relabel);

/// Creates a demonstrator for one collection in instances of `env_factory`. `config` is the
/// JSON object `{"variant": …, "seed": …, "spec": <the env instance's spec>}`.
pub type AugurDemonstratorCreateFn = unsafe extern "C" fn(
    factory: *const AugurDemonstratorFactory,
    env_factory: *const AugurEnvFactory,
    config: AugurStr,
    instance_out: *mut AugurInstance,
    vtable_out: *mut *const AugurDemonstratorVtable,
    error: *const AugurWriter,
) -> AugurStatus;

/// The scripted demonstrator an env factory offers (ABI 1.1, optional: see
/// [`AugurEnvFactory::demonstrator`]).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurDemonstratorFactory {
    pub struct_size: u32,
    /// What it offers, as static JSON (see `spec::DemonstratorOffer`: variants, the default
    /// variant, a one-line description, the env config collection needs).
    pub offer: AugurStr,
    /// Plugin-private data for `create`.
    pub user_data: *const c_void,
    /// [thread-safe] See [`AugurDemonstratorCreateFn`].
    pub create: AugurDemonstratorCreateFn,
}

/// Creates an env of `factory` (the entry's own struct, so one function can serve many ids).
/// Writes the instance and its vtable (plugin-owned, `'static`) to the out pointers. `config` is
/// a JSON object, or empty for defaults.
pub type AugurEnvCreateFn = unsafe extern "C" fn(
    factory: *const AugurEnvFactory,
    config: AugurStr,
    instance_out: *mut AugurInstance,
    vtable_out: *mut *const AugurEnvVtable,
    error: *const AugurWriter,
) -> AugurStatus;

/// Creates a model, as [`AugurEnvCreateFn`]. `config` carries the env dims and hyperparameters.
pub type AugurModelCreateFn = unsafe extern "C" fn(
    factory: *const AugurModelFactory,
    config: AugurStr,
    instance_out: *mut AugurInstance,
    vtable_out: *mut *const AugurModelVtable,
    error: *const AugurWriter,
) -> AugurStatus;

/// One environment kind a plugin offers, e.g. `antmaze-large-play-v2`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurEnvFactory {
    pub struct_size: u32,
    pub id: AugurStr,
    pub version: AugurStr,
    pub description: AugurStr,
    /// Plugin-private data for `create` (the SDK keeps its registration here).
    pub user_data: *const c_void,
    /// [thread-safe] See [`AugurEnvCreateFn`].
    pub create: AugurEnvCreateFn,
    /// ABI 1.1: the scripted demonstrator for this env (`'static`), or null for none. The host
    /// reads it only when `struct_size` covers it.
    pub demonstrator: *const AugurDemonstratorFactory,
}

/// The size of an ABI 1.0 env factory entry (before `demonstrator`).
pub const ENV_FACTORY_V1_0_SIZE: usize = core::mem::offset_of!(AugurEnvFactory, demonstrator);

/// One model kind a plugin offers, e.g. `pcdt`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurModelFactory {
    pub struct_size: u32,
    pub id: AugurStr,
    pub version: AugurStr,
    pub description: AugurStr,
    /// Plugin-private data for `create` (the SDK keeps its registration here).
    pub user_data: *const c_void,
    /// [thread-safe] See [`AugurModelCreateFn`].
    pub create: AugurModelCreateFn,
}

/// What `augur_plugin_entry` returns. The first three fields never move, in any version.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct AugurPluginDescriptor {
    pub abi_major: u16,
    pub abi_minor: u16,
    pub struct_size: u32,
    pub name: AugurStr,
    pub version: AugurStr,
    pub env_factories: *const AugurEnvFactory,
    pub env_factory_count: usize,
    pub model_factories: *const AugurModelFactory,
    pub model_factory_count: usize,
}

/// [thread-safe, fast, no side effects] The entry point's type. Returns a `'static` descriptor.
pub type AugurEntryFn = unsafe extern "C" fn() -> *const AugurPluginDescriptor;

impl AugurStr {
    pub const EMPTY: Self = Self { ptr: core::ptr::null(), len: 0 };

    pub const fn from_static(s: &'static str) -> Self {
        Self { ptr: s.as_ptr(), len: s.len() }
    }

    #[allow(clippy::should_implement_trait)] // borrows; FromStr would have to own
    pub fn from_str(s: &str) -> Self {
        Self { ptr: s.as_ptr(), len: s.len() }
    }

    /// # Safety
    /// `ptr` must point to `len` readable bytes that outlive `'a` (or `len` is 0).
    pub unsafe fn as_bytes<'a>(&self) -> &'a [u8] {
        if self.len == 0 || self.ptr.is_null() {
            &[]
        } else {
            // SAFETY: `ptr` is non-null and `len` > 0 here; the caller guarantees `len` readable bytes that outlive 'a.
            unsafe { core::slice::from_raw_parts(self.ptr, self.len) }
        }
    }

    /// # Safety
    /// As [`AugurStr::as_bytes`]. Invalid UTF-8 is replaced.
    pub unsafe fn to_string_lossy(&self) -> String {
        // SAFETY: this function has `as_bytes`'s contract, which the caller upholds; the bytes are copied out at once.
        String::from_utf8_lossy(unsafe { self.as_bytes() }).into_owned()
    }
}

impl AugurBytes {
    pub fn from_slice(s: &[u8]) -> Self {
        Self { ptr: s.as_ptr(), len: s.len() }
    }

    /// # Safety
    /// As [`AugurStr::as_bytes`].
    pub unsafe fn as_slice<'a>(&self) -> &'a [u8] {
        // SAFETY: the same pointer/length pair under the same contract as `AugurStr::as_bytes`, upheld by the caller.
        unsafe { AugurStr { ptr: self.ptr, len: self.len }.as_bytes() }
    }
}

impl AugurF32View {
    pub fn from_slice(s: &[f32]) -> Self {
        Self { ptr: s.as_ptr(), len: s.len() }
    }

    /// # Safety
    /// `ptr` must point to `len` readable f32 values that outlive `'a` (or `len` is 0).
    pub unsafe fn as_slice<'a>(&self) -> &'a [f32] {
        if self.len == 0 || self.ptr.is_null() {
            &[]
        } else {
            // SAFETY: `ptr` is non-null and `len` > 0 here; the caller guarantees `len` aligned, readable f32s for 'a.
            unsafe { core::slice::from_raw_parts(self.ptr, self.len) }
        }
    }
}

impl AugurF32Mut {
    pub fn from_slice(s: &mut [f32]) -> Self {
        Self { ptr: s.as_mut_ptr(), len: s.len() }
    }

    /// # Safety
    /// `ptr` must point to `len` writable f32 values, unaliased for `'a` (or `len` is 0).
    pub unsafe fn as_mut_slice<'a>(&self) -> &'a mut [f32] {
        if self.len == 0 || self.ptr.is_null() {
            &mut []
        } else {
            // SAFETY: `ptr` is non-null and `len` > 0 here; the caller guarantees `len` aligned, writable f32s,
            // unaliased for 'a (in the ABI: the host-owned output buffer of the current call).
            unsafe { core::slice::from_raw_parts_mut(self.ptr, self.len) }
        }
    }
}

/// Size of an ABI struct as written into its `struct_size` field.
pub const fn struct_size_of<T>() -> u32 {
    core::mem::size_of::<T>() as u32
}
