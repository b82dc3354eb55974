//! Calling into a plugin: status codes become [`CallError`]s carrying the plugin's message.

use augur_plugin::abi::{AugurInstance, AugurStatus, AugurWriter};
use augur_plugin::buffers::VecWriter;
use std::fmt;

/// A plugin function returned a non-OK status.
#[derive(Debug, Clone)]
pub struct CallError {
    /// `env 'antmaze-umaze-v2'` or `model 'pcdt'`, plus the plugin file.
    pub target: String,
    /// The ABI function, e.g. `step`.
    pub function: &'static str,
    pub status: AugurStatus,
    pub message: String,
}

impl fmt::Display for CallError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let msg = if self.message.is_empty() { "(the plugin gave no message)" } else { &self.message };
        if self.status == AugurStatus::CRASHED {
            // The message names the factory, call, file and moment already.
            return f.write_str(msg);
        }
        write!(f, "{}: {} failed ({}): {}", self.target, self.function, self.status.name(), msg)
    }
}

impl std::error::Error for CallError {}

impl CallError {
    pub fn is_panic(&self) -> bool {
        self.status == AugurStatus::PANIC || self.status == AugurStatus::POISONED || self.status == AugurStatus::CRASHED
    }
}

/// Runs one ABI call with a fresh error writer and turns its status into a `Result`.
pub(crate) fn checked(
    target: &str,
    function: &'static str,
    call: impl FnOnce(*const AugurWriter) -> AugurStatus,
) -> Result<(), CallError> {
    let mut error = VecWriter::new();
    let abi = error.as_abi();
    let status = {
        let _in_flight = super::fatal::InFlight::enter(target, function);
        call(&abi)
    };
    if status == AugurStatus::OK {
        Ok(())
    } else {
        Err(CallError { target: target.to_string(), function, status, message: error.into_string_lossy() })
    }
}

/// Tracks whether an instance is still usable: after a panic only `destroy` is allowed.
#[derive(Debug, Default)]
pub(crate) struct Health {
    broken: Option<String>,
}

impl Health {
    pub(crate) fn check(&self, target: &str, function: &'static str) -> Result<(), CallError> {
        match &self.broken {
            None => Ok(()),
            Some(why) => Err(CallError {
                target: target.to_string(),
                function,
                status: AugurStatus::POISONED,
                message: format!("the instance is unusable after an earlier fault ({why})"),
            }),
        }
    }

    /// Records a panic; passes the result through.
    pub(crate) fn observe<T>(&mut self, r: Result<T, CallError>) -> Result<T, CallError> {
        if let Err(e) = &r
            && e.is_panic()
            && self.broken.is_none()
        {
            self.broken = Some(format!("{}: {}", e.function, e.message));
        }
        r
    }

    pub(crate) fn is_broken(&self) -> bool {
        self.broken.is_some()
    }
}

/// A vtable as `create` hands it out: every ABI vtable starts with `struct_size: u32` and then
/// `destroy`.
pub(crate) trait Vtable: Sized + 'static {
    const KIND: &'static str;
    /// The smallest `struct_size` accepted: the oldest layout still served (fields appended
    /// later are read only where `struct_size` covers them).
    const MIN_SIZE: usize = core::mem::size_of::<Self>();
    /// The names of the vtable's function pointers that are null (read as raw words).
    fn null_fields(vt: *const Self) -> Vec<&'static str>;
    /// `destroy`, once `null_fields` found it non-null; read through the raw pointer, since the
    /// table may hold null entries that no Rust reference to it may see.
    ///
    /// # Safety
    /// `vt` covers the ABI 1.0 layout and its `destroy` is non-null.
    unsafe fn destroy_of(vt: *const Self) -> unsafe extern "C" fn(AugurInstance);
}

/// Runs a factory's `create` (`call` gets the instance and vtable out-pointers and the error
/// writer) and checks what it returned: non-null, a vtable of at least the ABI 1.0 size, no null
/// function pointers (the field is named). A refused instance is destroyed when its `destroy`
/// can be trusted, else leaked.
pub(crate) fn create_checked<V: Vtable>(
    target: &str,
    call: impl FnOnce(*mut AugurInstance, *mut *const V, *const AugurWriter) -> AugurStatus,
) -> Result<(AugurInstance, &'static V), CallError> {
    let bad = |message: String| CallError {
        target: target.to_string(),
        function: "create",
        status: AugurStatus::ERROR,
        message,
    };
    let mut inst: AugurInstance = core::ptr::null_mut();
    let mut vt: *const V = core::ptr::null();
    checked(target, "create", |err| call(&mut inst, &mut vt, err))?;
    if inst.is_null() || vt.is_null() {
        return Err(bad("create returned OK but a null instance or vtable".into()));
    }
    // SAFETY: `vt` is non-null (checked above) and every ABI vtable starts with its u32 struct_size.
    let size = unsafe { *(vt as *const u32) } as usize;
    if size < V::MIN_SIZE {
        // Cannot trust the table enough to call destroy; leak the instance.
        return Err(bad(format!("{} vtable struct_size {size} is below the oldest supported size", V::KIND)));
    }
    let nulls = V::null_fields(vt);
    if !nulls.is_empty() {
        if !nulls.contains(&"destroy") {
            // SAFETY: the table covers the 1.0 layout and `destroy` is non-null (checked above); this is the
            // refused instance's only destroy.
            unsafe { (V::destroy_of(vt))(inst) };
        }
        return Err(bad(format!("{} vtable has null function pointers: {}", V::KIND, nulls.join(", "))));
    }
    // SAFETY: non-null, at least the 1.0 size and without null function pointers (all checked above); vtables are
    // plugin-static and plugins are never unloaded.
    Ok((inst, unsafe { &*vt }))
}

/// Where an instance lives: in this process (its handle and vtable), or in an isolated plugin
/// process behind a channel (dropping the channel destroys it there).
pub(crate) enum Backend<V: Vtable> {
    Local { inst: AugurInstance, vt: &'static V },
    Remote(super::isolation::Channel),
}

impl<V: Vtable> Drop for Backend<V> {
    fn drop(&mut self) {
        if let Backend::Local { inst, vt } = *self {
            // SAFETY: `inst` was created with `vt`, whose `destroy` `create_checked` found non-null; this is its one
            // destroy (allowed after a panic too).
            unsafe { (V::destroy_of(vt))(inst) };
        }
    }
}

impl<V: Vtable> Backend<V> {
    pub(crate) fn is_remote(&self) -> bool {
        matches!(self, Backend::Remote(_))
    }

    /// One request to the isolated instance, its answer decoded by `read`; faults become
    /// [`CallError`]s through [`super::env::remote_error`].
    pub(crate) fn remote<T>(
        &mut self,
        target: &str,
        site: &dyn super::env::FaultSite,
        function: &'static str,
        request: super::isolation::wire::Frame,
        read: impl FnOnce(&mut super::isolation::wire::Fields) -> Result<T, String>,
    ) -> Result<T, CallError> {
        let Backend::Remote(ch) = self else { unreachable!("remote call on a local instance") };
        match ch.call(request) {
            Ok(mut f) => read(&mut f).map_err(|m| CallError {
                target: target.into(),
                function,
                status: AugurStatus::ERROR,
                message: format!("malformed answer from the plugin process: {m}"),
            }),
            Err(e) => Err(super::env::remote_error(target, site, function, e)),
        }
    }
}
