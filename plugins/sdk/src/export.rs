//! The plugin descriptor and `export_plugin!` (the thunks it points to run under
//! [`crate::guard`]).

use crate::abi::*;
use crate::env::EnvRegistration;
use crate::model::ModelRegistration;
use std::panic::catch_unwind;
use std::sync::OnceLock;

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
                    demonstrator: r
                        .demonstrator
                        .map_or(core::ptr::null(), |d| crate::demonstrator::factory(r.id, d) as *const _),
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
