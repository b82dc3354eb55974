//! A safe handle to one model instance living in a plugin.

use super::call::{CallError, Health, checked};
use super::loader::ModelFactory;
use augur_plugin::abi::*;
use augur_plugin::buffers::{MetricCollector, SliceReader, TensorCollector, VecWriter};
use augur_plugin::spec::ModelDescription;
use augur_plugin::{Tensor, named_views};
use serde_json::Value;

/// A model instance. [worker]: usable from any thread, one at a time (`Send`, not `Sync`).
pub struct ModelInstance {
    inst: AugurInstance,
    vt: &'static AugurModelVtable,
    description: ModelDescription,
    target: String,
    health: Health,
}

// SAFETY: the ABI's model functions (destroy too) are [instance]: any thread, never concurrently; every plugin
// call here takes `&mut self` or runs in drop, and the type is not `Sync`.
unsafe impl Send for ModelInstance {}

impl Drop for ModelInstance {
    fn drop(&mut self) {
        // SAFETY: `inst` was created with `vt` and is destroyed exactly once, here (allowed after a panic too).
        unsafe { (self.vt.destroy)(self.inst) };
    }
}

impl ModelInstance {
    /// Creates a model with a JSON config (env dims such as `observation_dim`, `action_dim`,
    /// `goal_dim`, plus hyperparameters) and reads its description.
    pub fn create(factory: &ModelFactory, config: &Value) -> Result<Self, CallError> {
        let target = format!("model '{}' ({})", factory.id, factory.path.display());
        let f = factory.raw.get();
        let config = serde_json::to_string(config).expect("a JSON value serialises");
        let mut inst: AugurInstance = core::ptr::null_mut();
        let mut vt: *const AugurModelVtable = core::ptr::null();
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
        let vt: &'static AugurModelVtable = unsafe { &*vt };
        if (vt.struct_size as usize) < core::mem::size_of::<AugurModelVtable>() {
            return Err(bad(format!("model vtable struct_size {} is below the ABI 1.0 size", vt.struct_size)));
        }
        let mut out = VecWriter::new();
        // SAFETY: `inst` is a fresh instance of `vt`, used only on this thread; `out` and `err` outlive the call.
        let described = checked(&target, "describe", |err| unsafe { (vt.describe)(inst, &out.as_abi(), err) })
            .and_then(|()| {
                ModelDescription::parse(&String::from_utf8_lossy(&out.buf)).map_err(|e| CallError {
                    target: target.clone(),
                    function: "describe",
                    status: AugurStatus::ERROR,
                    message: e,
                })
            });
        match described {
            Ok(description) => Ok(Self { inst, vt, description, target, health: Health::default() }),
            Err(e) => {
                // SAFETY: `inst` was never wrapped in `Self`, so this is its one and only destroy.
                unsafe { (vt.destroy)(inst) };
                Err(e)
            }
        }
    }

    pub fn description(&self) -> &ModelDescription {
        &self.description
    }

    pub fn target(&self) -> &str {
        &self.target
    }

    pub fn is_unusable(&self) -> bool {
        self.health.is_broken()
    }

    /// One optimisation step; returns the metrics the plugin reported.
    pub fn train_step(&mut self, phase: &str, batch: &[(String, Tensor)]) -> Result<Vec<(String, f64)>, CallError> {
        self.health.check(&self.target, "train_step")?;
        let views = named_views(batch);
        let mut metrics = MetricCollector::default();
        let (inst, vt, sink) = (self.inst, self.vt, metrics.as_abi());
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `views` borrow `batch`, and they,
        // `phase`, `metrics` (behind `sink`) and `err` outlive the call.
        let r = checked(&self.target, "train_step", |err| unsafe {
            (vt.train_step)(inst, AugurStr::from_str(phase), views.as_ptr(), views.len(), &sink, err)
        });
        self.health.observe(r)?;
        Ok(metrics.metrics)
    }

    /// Actions for `n` contexts: `n × action_dim` values.
    pub fn act(&mut self, context: &[(String, Tensor)], n: usize) -> Result<Vec<f32>, CallError> {
        self.health.check(&self.target, "act")?;
        let views = named_views(context);
        let mut actions = vec![0.0f32; n * self.description.action_dim];
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `views` borrow `context`, and they,
        // `actions` (n x action dim) and `err` outlive the call.
        let r = checked(&self.target, "act", |err| unsafe {
            (vt.act)(inst, views.as_ptr(), views.len(), AugurF32Mut::from_slice(&mut actions), err)
        });
        self.health.observe(r)?;
        Ok(actions)
    }

    /// Named predictions (e.g. future states, latent codes) for the contexts.
    pub fn predict(&mut self, context: &[(String, Tensor)]) -> Result<Vec<(String, Tensor)>, CallError> {
        self.health.check(&self.target, "predict")?;
        let views = named_views(context);
        let mut sink = TensorCollector::default();
        let (inst, vt, abi) = (self.inst, self.vt, sink.as_abi());
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `views` borrow `context`, and they,
        // `sink` (behind `abi`) and `err` outlive the call.
        let r = checked(&self.target, "predict", |err| unsafe {
            (vt.predict)(inst, views.as_ptr(), views.len(), &abi, err)
        });
        self.health.observe(r)?;
        if let Some(e) = sink.errors.first() {
            return Err(CallError {
                target: self.target.clone(),
                function: "predict",
                status: AugurStatus::ERROR,
                message: e.clone(),
            });
        }
        Ok(sink.tensors)
    }

    pub fn save(&mut self) -> Result<Vec<u8>, CallError> {
        self.health.check(&self.target, "save")?;
        let mut out = VecWriter::new();
        let (inst, vt) = (self.inst, self.vt);
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `out` and `err` outlive the call.
        let r = checked(&self.target, "save", |err| unsafe { (vt.save)(inst, &out.as_abi(), err) });
        self.health.observe(r)?;
        Ok(out.buf)
    }

    pub fn load(&mut self, bytes: &[u8]) -> Result<(), CallError> {
        self.health.check(&self.target, "load")?;
        let mut reader = SliceReader::new(bytes);
        let (inst, vt, abi) = (self.inst, self.vt, reader.as_abi());
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `reader` (behind `abi`, borrowing
        // `bytes`) and `err` outlive the call.
        let r = checked(&self.target, "load", |err| unsafe { (vt.load)(inst, &abi, err) });
        self.health.observe(r)
    }
}
