//! A safe handle to one model instance living in a plugin.

use super::call::{Backend, CallError, Health, checked, create_checked};
use super::env::{FaultSite, SiteName, create_remote, first_non_finite};
use super::isolation::server::tag;
use super::isolation::wire::{Fields, Frame};
use super::loader::{FactoryHandle, ModelFactory, abi_vtable};
use augur_plugin::abi::*;
use augur_plugin::buffers::{MetricCollector, SliceReader, TensorCollector, VecWriter};
use augur_plugin::spec::ModelDescription;
use augur_plugin::{Tensor, named_views};
use serde_json::Value;

/// A model instance. [worker]: usable from any thread, one at a time (`Send`, not `Sync`).
pub struct ModelInstance {
    backend: Backend<AugurModelVtable>,
    description: ModelDescription,
    target: String,
    health: Health,
    site: Site,
}

/// Where in its life the model is, for fault messages: "at train step 12".
#[derive(Default)]
struct Site {
    name: SiteName,
    train_steps: u64,
    acts: u64,
}

impl FaultSite for Site {
    fn name(&self) -> &SiteName {
        &self.name
    }
    fn at(&self, function: &str) -> String {
        match function {
            "train_step" => format!("at train step {}", self.train_steps),
            "act" | "predict" => format!("at act call {} (after {} train steps)", self.acts, self.train_steps),
            "create" | "describe" => "while creating the instance".into(),
            _ => format!("after {} train steps", self.train_steps),
        }
    }
}

// SAFETY: the ABI's model functions (destroy too) are [instance]: any thread, never concurrently; every plugin
// call here takes `&mut self` or runs in drop, and the type is not `Sync`. A remote instance is a socket.
unsafe impl Send for ModelInstance {}

abi_vtable!(AugurModelVtable, "model", [destroy, describe, train_step, act, predict, save, load]);

impl ModelInstance {
    /// Creates a model with a JSON config (env dims such as `observation_dim`, `action_dim`,
    /// `goal_dim`, plus hyperparameters) and reads its description. Isolated factories create
    /// it in their plugin process.
    pub fn create(factory: &ModelFactory, config: &Value) -> Result<Self, CallError> {
        let target = format!("model '{}' ({})", factory.id, factory.path.display());
        let site = Site { name: SiteName::of(&factory.id, &factory.path), ..Site::default() };
        let config = serde_json::to_string(config).expect("a JSON value serialises");
        let bad = |function: &'static str, message: String| CallError {
            target: target.clone(),
            function,
            status: AugurStatus::ERROR,
            message,
        };
        let (backend, description) = match &factory.handle {
            FactoryHandle::Isolated(plugin) => {
                let (ch, text) = create_remote(plugin, 1, &target, &site, &factory.id, &config)?;
                (Backend::Remote(ch), ModelDescription::parse(&text).map_err(|e| bad("describe", e))?)
            }
            FactoryHandle::Local(ptr) => {
                let f = ptr.0;
                // SAFETY: `f` is an entry of at least the 1.0 size in a never-unloaded plugin (checked at load), and
                // `create` lies in the 1.0 layout; read alone, as an older entry is shorter than the struct.
                let create = unsafe { core::ptr::addr_of!((*f).create).read() };
                // SAFETY: `create` was checked non-null at load and is [thread-safe]; `config`, the out pointers and
                // `err` outlive the call.
                let (inst, vt) = create_checked::<AugurModelVtable>(&target, |inst, vt, err| unsafe {
                    create(f, AugurStr::from_str(&config), inst, vt, err)
                })?;
                let mut out = VecWriter::new();
                // SAFETY: `inst` is a fresh instance of `vt`, used only on this thread; `out` and `err` outlive the call.
                let described = checked(&target, "describe", |err| unsafe { (vt.describe)(inst, &out.as_abi(), err) })
                    .and_then(|()| {
                        ModelDescription::parse(&String::from_utf8_lossy(&out.buf)).map_err(|e| bad("describe", e))
                    });
                match described {
                    Ok(d) => (Backend::Local { inst, vt }, d),
                    Err(e) => {
                        // SAFETY: `inst` was never wrapped in `Self`, so this is its one and only destroy.
                        unsafe { (vt.destroy)(inst) };
                        return Err(e);
                    }
                }
            }
        };
        Ok(Self { backend, description, target, health: Health::default(), site })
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

    /// True when the instance runs in an isolated plugin process.
    pub fn is_isolated(&self) -> bool {
        self.backend.is_remote()
    }

    fn remote<T>(
        &mut self,
        function: &'static str,
        request: Frame,
        read: impl FnOnce(&mut Fields) -> Result<T, String>,
    ) -> Result<T, CallError> {
        let r = self.backend.remote(&self.target, &self.site, function, request, read);
        self.health.observe(r)
    }

    fn error(&self, function: &'static str, message: String) -> CallError {
        CallError { target: self.target.clone(), function, status: AugurStatus::ERROR, message }
    }

    /// One optimisation step; returns the metrics the plugin reported, which must include a
    /// `loss` (the ABI's contract). A non-finite loss is returned as it is: the training loop
    /// reports it as divergence.
    pub fn train_step(&mut self, phase: &str, batch: &[(String, Tensor)]) -> Result<Vec<(String, f64)>, CallError> {
        self.health.check(&self.target, "train_step")?;
        self.site.train_steps += 1;
        let metrics = match self.backend {
            Backend::Local { inst, vt } => {
                let views = named_views(batch);
                let mut metrics = MetricCollector::default();
                let sink = metrics.as_abi();
                // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `views` borrow `batch`, and
                // they, `phase`, `metrics` (behind `sink`) and `err` outlive the call.
                let r = checked(&self.target, "train_step", |err| unsafe {
                    (vt.train_step)(inst, AugurStr::from_str(phase), views.as_ptr(), views.len(), &sink, err)
                });
                self.health.observe(r)?;
                metrics.metrics
            }
            Backend::Remote(_) => {
                let req = Frame::new(tag::TRAIN_STEP).str(phase).tensors(batch);
                self.remote("train_step", req, |f| {
                    let n = f.u32()? as usize;
                    (0..n).map(|_| Ok((f.str()?, f.f64()?))).collect::<Result<Vec<_>, String>>()
                })?
            }
        };
        if !metrics.iter().any(|(name, _)| name == "loss") {
            let names: Vec<&str> = metrics.iter().map(|(n, _)| n.as_str()).collect();
            return Err(self.error(
                "train_step",
                format!(
                    "{}.train_step reported no 'loss' metric (phase '{phase}'; it reported: {});                      every train_step must report one",
                    self.site.name.id,
                    if names.is_empty() { "nothing".to_string() } else { names.join(", ") }
                ),
            ));
        }
        Ok(metrics)
    }

    /// Actions for `n` contexts: `n × action_dim` values.
    pub fn act(&mut self, context: &[(String, Tensor)], n: usize) -> Result<Vec<f32>, CallError> {
        self.health.check(&self.target, "act")?;
        self.site.acts += 1;
        let mut actions = vec![0.0f32; n * self.description.action_dim];
        match self.backend {
            Backend::Local { inst, vt } => {
                let views = named_views(context);
                // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `views` borrow `context`, and
                // they, `actions` (n x action dim) and `err` outlive the call.
                let r = checked(&self.target, "act", |err| unsafe {
                    (vt.act)(inst, views.as_ptr(), views.len(), AugurF32Mut::from_slice(&mut actions), err)
                });
                self.health.observe(r)?;
            }
            Backend::Remote(_) => {
                let req = Frame::new(tag::ACT).tensors(context).u64(n as u64);
                self.remote("act", req, |f| f.f32s_into(&mut actions))?;
            }
        }
        if let Some(at) = first_non_finite(&actions) {
            return Err(self.error(
                "act",
                format!(
                    "{}.act returned a non-finite action value {at}; the model plugin produced it",
                    self.site.name.id
                ),
            ));
        }
        Ok(actions)
    }

    /// Named predictions (e.g. future states, latent codes) for the contexts.
    pub fn predict(&mut self, context: &[(String, Tensor)]) -> Result<Vec<(String, Tensor)>, CallError> {
        self.health.check(&self.target, "predict")?;
        let tensors = match self.backend {
            Backend::Local { inst, vt } => {
                let views = named_views(context);
                let mut sink = TensorCollector::default();
                let abi = sink.as_abi();
                // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `views` borrow `context`, and
                // they, `sink` (behind `abi`) and `err` outlive the call.
                let r = checked(&self.target, "predict", |err| unsafe {
                    (vt.predict)(inst, views.as_ptr(), views.len(), &abi, err)
                });
                self.health.observe(r)?;
                if let Some(e) = sink.errors.first() {
                    return Err(self.error("predict", e.clone()));
                }
                sink.tensors
            }
            Backend::Remote(_) => self.remote("predict", Frame::new(tag::PREDICT).tensors(context), |f| f.tensors())?,
        };
        for (name, t) in &tensors {
            if let Some(at) = t.as_f32().and_then(first_non_finite) {
                return Err(self.error(
                    "predict",
                    format!(
                        "{}.predict returned a non-finite value {at} in '{name}'; the model plugin produced it",
                        self.site.name.id
                    ),
                ));
            }
        }
        Ok(tensors)
    }

    pub fn save(&mut self) -> Result<Vec<u8>, CallError> {
        self.health.check(&self.target, "save")?;
        let Backend::Local { inst, vt } = self.backend else {
            return self.remote("save", Frame::new(tag::SAVE), |f| Ok(f.bytes()?.to_vec()));
        };
        let mut out = VecWriter::new();
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `out` and `err` outlive the call.
        let r = checked(&self.target, "save", |err| unsafe { (vt.save)(inst, &out.as_abi(), err) });
        self.health.observe(r)?;
        Ok(out.buf)
    }

    pub fn load(&mut self, bytes: &[u8]) -> Result<(), CallError> {
        self.health.check(&self.target, "load")?;
        let Backend::Local { inst, vt } = self.backend else {
            return self.remote("load", Frame::new(tag::LOAD).bytes(bytes), |_| Ok(()));
        };
        let mut reader = SliceReader::new(bytes);
        let abi = reader.as_abi();
        // SAFETY: `inst` belongs to `vt`, `&mut self` excludes concurrent calls; `reader` (behind `abi`, borrowing
        // `bytes`) and `err` outlive the call.
        let r = checked(&self.target, "load", |err| unsafe { (vt.load)(inst, &abi, err) });
        self.health.observe(r)
    }
}
