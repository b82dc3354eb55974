//! The plugin descriptor, the panic guard every thunk runs under, and `export_plugin!`.

use crate::abi::*;
use crate::buffers::write_to;
use crate::env::EnvRegistration;
use crate::error::{Error, Result};
use crate::model::ModelRegistration;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::OnceLock;

/// An instance that a panic poisons.
pub(crate) trait Poison {
    fn poisoned(&mut self) -> &mut bool;
}

pub(crate) unsafe fn write_error(error: *const AugurWriter, msg: &str) {
    // SAFETY: forwarded contract: callers pass an `error` that is null or a writer valid for the current call.
    unsafe { write_to(error, msg.as_bytes()) }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_string()
    }
}

/// Runs `f` on the instance behind `inst`: refuses poisoned instances, catches panics (poisoning
/// the instance), and turns errors into a status plus a message.
pub(crate) unsafe fn guarded<C: Poison>(
    inst: AugurInstance,
    error: *const AugurWriter,
    f: impl FnOnce(&mut C) -> Result<()>,
) -> AugurStatus {
    // SAFETY: the caller passes null or an instance our `create` leaked from a `Box<C>` (the vtable matches the
    // instance); the [instance] rule means no other call holds a reference to it now.
    let Some(cell) = (unsafe { (inst as *mut C).as_mut() }) else {
        // SAFETY: `error` is null or the host's writer for the current call (`guarded`'s contract).
        unsafe { write_error(error, "null instance") };
        return AugurStatus::INVALID_ARGUMENT;
    };
    if *cell.poisoned() {
        // SAFETY: `error` is null or the host's writer for the current call (`guarded`'s contract).
        unsafe { write_error(error, "instance is poisoned by an earlier panic; only destroy is allowed") };
        return AugurStatus::POISONED;
    }
    let cell_ptr: *mut C = cell;
    // SAFETY: `cell_ptr` comes from the unique `&mut C` above, which is not used again, so `f` gets the only
    // reference.
    match catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *cell_ptr }))) {
        Ok(Ok(())) => AugurStatus::OK,
        Ok(Err(e)) => {
            // SAFETY: `error` is null or the host's writer for the current call (`guarded`'s contract).
            unsafe { write_error(error, e.message()) };
            e.status()
        }
        Err(payload) => {
            // SAFETY: the closure and its `&mut C` died when the panic unwound out of it; `cell_ptr` is again the only
            // access to the still-allocated instance.
            unsafe { *(*cell_ptr).poisoned() = true };
            // SAFETY: `error` is null or the host's writer for the current call (`guarded`'s contract).
            unsafe { write_error(error, &format!("plugin panicked: {}", panic_message(payload.as_ref()))) };
            AugurStatus::PANIC
        }
    }
}

/// As [`guarded`], for calls without an instance (factories).
pub(crate) fn guarded_free(error: *const AugurWriter, f: impl FnOnce() -> Result<()>) -> AugurStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => AugurStatus::OK,
        Ok(Err(e)) => {
            // SAFETY: the only callers are the factory `create` thunks, which pass the host's `error`: null or a writer
            // valid for this call.
            unsafe { write_error(error, e.message()) };
            e.status()
        }
        Err(payload) => {
            // SAFETY: the only callers are the factory `create` thunks, which pass the host's `error`: null or a writer
            // valid for this call.
            unsafe { write_error(error, &format!("plugin panicked: {}", panic_message(payload.as_ref()))) };
            AugurStatus::PANIC
        }
    }
}

/// Parses an optional JSON-object argument; empty means `{}`.
pub(crate) fn parse_json_arg(what: &str, s: AugurStr) -> Result<serde_json::Value> {
    // SAFETY: the only callers pass a `config`/`options` argument, which the host lends for the current call.
    let bytes = unsafe { s.as_bytes() };
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Ok(serde_json::Value::Object(Default::default()));
    }
    let v: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| Error::invalid(format!("{what} is not valid JSON: {e}")))?;
    if !v.is_object() {
        return Err(Error::invalid(format!("{what} must be a JSON object")));
    }
    Ok(v)
}

/// A plugin's descriptor and the factory tables it points into; built once, never freed.
pub struct Plugin {
    descriptor: AugurPluginDescriptor,
}

// SAFETY: the descriptor only points to leaked, never-mutated 'static data (factory tables, registrations,
// string literals), so moving it to another thread is fine.
unsafe impl Send for Plugin {}
// SAFETY: that data has no interior mutability; shared access from any thread only reads it.
unsafe impl Sync for Plugin {}

impl Plugin {
    pub fn new(
        name: &'static str,
        version: &'static str,
        envs: Vec<EnvRegistration>,
        models: Vec<ModelRegistration>,
    ) -> Self {
        let or_plugin = |v: &'static str| if v.is_empty() { version } else { v };
        let env_factories: Vec<AugurEnvFactory> = envs
            .into_iter()
            .map(|r| {
                let r: &'static EnvRegistration = Box::leak(Box::new(r));
                AugurEnvFactory {
                    struct_size: struct_size_of::<AugurEnvFactory>(),
                    id: AugurStr::from_static(r.id),
                    version: AugurStr::from_static(or_plugin(r.version)),
                    description: AugurStr::from_static(r.description),
                    user_data: (r as *const EnvRegistration).cast(),
                    create: crate::env::create,
                }
            })
            .collect();
        let model_factories: Vec<AugurModelFactory> = models
            .into_iter()
            .map(|r| {
                let r: &'static ModelRegistration = Box::leak(Box::new(r));
                AugurModelFactory {
                    struct_size: struct_size_of::<AugurModelFactory>(),
                    id: AugurStr::from_static(r.id),
                    version: AugurStr::from_static(or_plugin(r.version)),
                    description: AugurStr::from_static(r.description),
                    user_data: (r as *const ModelRegistration).cast(),
                    create: crate::model::create,
                }
            })
            .collect();
        let envs: &'static [AugurEnvFactory] = Box::leak(env_factories.into_boxed_slice());
        let models: &'static [AugurModelFactory] = Box::leak(model_factories.into_boxed_slice());
        Self {
            descriptor: AugurPluginDescriptor {
                abi_major: AUGUR_ABI_MAJOR,
                abi_minor: AUGUR_ABI_MINOR,
                struct_size: struct_size_of::<AugurPluginDescriptor>(),
                name: AugurStr::from_static(name),
                version: AugurStr::from_static(version),
                env_factories: envs.as_ptr(),
                env_factory_count: envs.len(),
                model_factories: models.as_ptr(),
                model_factory_count: models.len(),
            },
        }
    }

    pub fn descriptor(&self) -> *const AugurPluginDescriptor {
        &self.descriptor
    }
}

/// Used by [`export_plugin!`]: builds the plugin once; a panic while building returns null.
#[doc(hidden)]
pub fn __entry_impl(cell: &'static OnceLock<Plugin>, build: fn() -> Plugin) -> *const AugurPluginDescriptor {
    catch_unwind(|| cell.get_or_init(build).descriptor()).unwrap_or(core::ptr::null())
}

/// Exports the plugin's entry symbol.
///
/// ```ignore
/// augur_plugin::export_plugin! {
///     name: "my-envs",
///     version: env!("CARGO_PKG_VERSION"),
///     envs: [EnvRegistration::new("my-env-v0", "what it is", |_id, cfg| Ok(Box::new(MyEnv::new(cfg)?)))],
///     models: [],
/// }
/// ```
#[macro_export]
macro_rules! export_plugin {
    (name: $name:expr, version: $version:expr, envs: [$($env:expr),* $(,)?], models: [$($model:expr),* $(,)?] $(,)?) => {
        /// [thread-safe, fast, no side effects] augur's plugin entry point.
        // SAFETY: `augur_plugin_entry` is the ABI's one entry symbol, exported once per plugin (one invocation of
        // this macro), with exactly the `AugurEntryFn` signature.
        #[unsafe(no_mangle)]
        pub extern "C" fn augur_plugin_entry() -> *const $crate::abi::AugurPluginDescriptor {
            static PLUGIN: ::std::sync::OnceLock<$crate::Plugin> = ::std::sync::OnceLock::new();
            fn build() -> $crate::Plugin {
                $crate::Plugin::new($name, $version, vec![$($env),*], vec![$($model),*])
            }
            $crate::__entry_impl(&PLUGIN, build)
        }
    };
}
