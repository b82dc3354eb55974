//! Calling into a plugin: status codes become [`CallError`]s carrying the plugin's message.

use augur_plugin::abi::{AugurStatus, AugurWriter};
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
