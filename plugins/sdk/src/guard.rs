//! The panic guard every ABI thunk runs under (poisoning, error messages) and the JSON-argument
//! helper the env and model thunks share. A leaf: it knows no registration or descriptor.

use crate::abi::*;
use crate::buffers::write_to;
use crate::error::{Error, Result};
use std::panic::{AssertUnwindSafe, catch_unwind};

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
