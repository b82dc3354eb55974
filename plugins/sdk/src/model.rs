//! The safe model trait and the `extern "C"` thunks that expose it.

use crate::abi::*;
use crate::buffers::{AbiRead, AbiWrite, write_to};
use crate::error::{Error, Result, expect_len};
use crate::guard::{guarded, parse_json_arg};
use crate::spec::ModelDescription;
use crate::tensor::{Batch, Tensor};
use serde_json::Value;

/// A trainable policy, implemented by a plugin author.
pub trait Model: Send + 'static {
    /// Called once, when the instance is created; the thunks cache it.
    fn describe(&self) -> ModelDescription;
    /// One optimisation step of `phase`; returns metrics, at least `("loss", _)`.
    fn train_step(&mut self, phase: &str, batch: &Batch) -> Result<Vec<(String, f64)>>;
    /// Fills `actions` (N × action dim) for the N contexts in `context`.
    fn act(&mut self, context: &Batch, actions: &mut [f32]) -> Result<()>;
    /// Named outputs for the contexts (predicted future states, latent codes, ...).
    fn predict(&mut self, _context: &Batch) -> Result<Vec<(String, Tensor)>> {
        Ok(vec![])
    }
    fn save(&self, out: &mut dyn std::io::Write) -> Result<()>;
    fn load(&mut self, input: &mut dyn std::io::Read) -> Result<()>;
}

/// One model id a plugin offers and how to build it from its JSON config.
#[derive(Clone, Copy)]
pub struct ModelRegistration {
    pub id: &'static str,
    /// Empty: the plugin's version.
    pub version: &'static str,
    pub description: &'static str,
    pub create: fn(id: &str, config: &Value) -> Result<Box<dyn Model>>,
}

impl ModelRegistration {
    pub const fn new(
        id: &'static str,
        description: &'static str,
        create: fn(&str, &Value) -> Result<Box<dyn Model>>,
    ) -> Self {
        Self { id, version: "", description, create }
    }
}

pub(crate) struct ModelCell {
    model: Box<dyn Model>,
    description: ModelDescription,
    description_json: String,
    poisoned: bool,
}

impl crate::guard::Poison for ModelCell {
    fn poisoned(&mut self) -> &mut bool {
        &mut self.poisoned
    }
}

pub(crate) unsafe extern "C" fn create(
    factory: *const AugurModelFactory,
    config: AugurStr,
    instance_out: *mut AugurInstance,
    vtable_out: *mut *const AugurModelVtable,
    error: *const AugurWriter,
) -> AugurStatus {
    crate::guard::guarded_free(error, || {
        // SAFETY: `factory` is null or the host's pointer into our leaked 'static factory table, whose `user_data` is
        // the leaked `&'static ModelRegistration` set in `Plugin::new`; `as_ref` maps null to `None` in both.
        let reg = unsafe { factory.as_ref() }
            .and_then(|f| unsafe { (f.user_data as *const ModelRegistration).as_ref() })
            .ok_or_else(|| Error::invalid("null factory"))?;
        if instance_out.is_null() || vtable_out.is_null() {
            return Err(Error::invalid("null out pointer"));
        }
        let config = parse_json_arg("config", config)?;
        let model = (reg.create)(reg.id, &config)?;
        let description = model.describe();
        let description_json = serde_json::to_string(&description)?;
        let cell = Box::new(ModelCell { model, description, description_json, poisoned: false });
        // SAFETY: both out pointers are non-null (checked above) and host-owned, writable for this call; the instance
        // is a fresh `Box<ModelCell>` that the host frees through our `destroy`.
        unsafe {
            *instance_out = Box::into_raw(cell).cast();
            *vtable_out = &VTABLE;
        }
        Ok(())
    })
}

pub(crate) static VTABLE: AugurModelVtable = AugurModelVtable {
    struct_size: struct_size_of::<AugurModelVtable>(),
    destroy,
    describe,
    train_step,
    act,
    predict,
    save,
    load,
};

unsafe extern "C" fn destroy(model: AugurInstance) {
    if !model.is_null() {
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: `model` is non-null and came from `Box::into_raw` in `create`; the ABI allows destroy once and no
            // call on the instance afterwards, so we own it.
            drop(unsafe { Box::from_raw(model as *mut ModelCell) })
        }));
    }
}

unsafe extern "C" fn describe(model: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `model` is a `ModelCell` from our `create` (the host passes instances with the vtable they came with),
    // never concurrently ([instance]); `out` and `error` are null or host writers valid for this call.
    unsafe {
        guarded(model, error, |c: &mut ModelCell| {
            write_to(out, c.description_json.as_bytes());
            Ok(())
        })
    }
}

unsafe extern "C" fn train_step(
    model: AugurInstance,
    phase: AugurStr,
    fields: *const AugurNamedTensor,
    count: usize,
    metrics: *const AugurMetricSink,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: `model` is our `ModelCell` ([instance]); `phase`, `fields[..count]` and `metrics` are lent for this
    // call, and the sink is called only here, on the calling thread ([same thread]).
    unsafe {
        guarded(model, error, |c: &mut ModelCell| {
            let phase = std::str::from_utf8(phase.as_bytes()).map_err(|_| Error::invalid("phase name is not UTF-8"))?;
            if !c.description.phases.iter().any(|p| p.name == phase) {
                let names: Vec<&str> = c.description.phases.iter().map(|p| p.name.as_str()).collect();
                return Err(Error::invalid(format!("unknown phase '{phase}' (this model trains {names:?})")));
            }
            let batch = Batch::from_abi(fields, count)?;
            let out = c.model.train_step(phase, &batch)?;
            if let Some(sink) = metrics.as_ref() {
                for (name, value) in &out {
                    (sink.put)(sink.ctx, AugurStr::from_str(name), *value);
                }
            }
            Ok(())
        })
    }
}

unsafe extern "C" fn act(
    model: AugurInstance,
    fields: *const AugurNamedTensor,
    count: usize,
    actions_out: AugurF32Mut,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: `model` is our `ModelCell` ([instance]); `fields[..count]` is lent for this call, and `actions_out`
    // is a host-owned, unaliased buffer of `len` f32s (length checked first).
    unsafe {
        guarded(model, error, |c: &mut ModelCell| {
            let batch = Batch::from_abi(fields, count)?;
            let n = batch.fields.first().and_then(|(_, t)| t.shape.first().copied()).unwrap_or(0).max(0) as usize;
            expect_len("actions buffer", actions_out.len, n * c.description.action_dim)?;
            c.model.act(&batch, actions_out.as_mut_slice())
        })
    }
}

unsafe extern "C" fn predict(
    model: AugurInstance,
    fields: *const AugurNamedTensor,
    count: usize,
    out: *const AugurTensorSink,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: `model` is our `ModelCell` ([instance]); `fields[..count]` is lent for this call; `out` is null or the
    // host's sink, called on this thread with views of `tensors`, which outlive each `put` (the host copies).
    unsafe {
        guarded(model, error, |c: &mut ModelCell| {
            let batch = Batch::from_abi(fields, count)?;
            let tensors = c.model.predict(&batch)?;
            if let Some(sink) = out.as_ref() {
                for (name, t) in &tensors {
                    let view = t.as_abi();
                    (sink.put)(sink.ctx, AugurStr::from_str(name), &view);
                }
            }
            Ok(())
        })
    }
}

unsafe extern "C" fn save(model: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `model` is our `ModelCell` ([instance]); `out` is null or the host's writer for this call, and
    // `AbiWrite` stays on this thread and inside this call (`save` only borrows it as a non-`Send` `&mut dyn Write`).
    unsafe { guarded(model, error, |c: &mut ModelCell| c.model.save(&mut AbiWrite::new(out))) }
}

unsafe extern "C" fn load(model: AugurInstance, input: *const AugurReader, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `model` is our `ModelCell` ([instance]); `input` is null or the host's reader for this call, and
    // `AbiRead` stays on this thread and inside this call (`load` only borrows it as a non-`Send` `&mut dyn Read`).
    unsafe { guarded(model, error, |c: &mut ModelCell| c.model.load(&mut AbiRead::new(input))) }
}
