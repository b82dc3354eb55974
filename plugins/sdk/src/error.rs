use std::fmt;

/// An error a plugin reports to the host. The kind picks the ABI status code.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    /// A caller's argument is wrong (size, shape, content): `INVALID_ARGUMENT`.
    InvalidArgument(String),
    /// The function is not implemented by this plugin: `UNSUPPORTED`.
    Unsupported(String),
    /// Anything else: `ERROR`.
    Failed(String),
    /// A training step's loss was not finite and no update was made: `DIVERGED`.
    Diverged(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn invalid(msg: impl Into<String>) -> Self {
        Self::InvalidArgument(msg.into())
    }
    pub fn unsupported(msg: impl Into<String>) -> Self {
        Self::Unsupported(msg.into())
    }
    pub fn failed(msg: impl Into<String>) -> Self {
        Self::Failed(msg.into())
    }
    pub fn diverged(msg: impl Into<String>) -> Self {
        Self::Diverged(msg.into())
    }
    pub fn message(&self) -> &str {
        match self {
            Self::InvalidArgument(m) | Self::Unsupported(m) | Self::Failed(m) | Self::Diverged(m) => m,
        }
    }
    /// The same kind of error with `prefix: ` before its message.
    pub fn prefixed(self, prefix: &str) -> Self {
        match self {
            Self::InvalidArgument(m) => Self::InvalidArgument(format!("{prefix}: {m}")),
            Self::Unsupported(m) => Self::Unsupported(format!("{prefix}: {m}")),
            Self::Failed(m) => Self::Failed(format!("{prefix}: {m}")),
            Self::Diverged(m) => Self::Diverged(format!("{prefix}: {m}")),
        }
    }
    pub(crate) fn status(&self) -> crate::abi::AugurStatus {
        use crate::abi::AugurStatus;
        match self {
            Self::InvalidArgument(_) => AugurStatus::INVALID_ARGUMENT,
            Self::Unsupported(_) => AugurStatus::UNSUPPORTED,
            Self::Failed(_) => AugurStatus::ERROR,
            Self::Diverged(_) => AugurStatus::DIVERGED,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.message())
    }
}

// Like anyhow: any std error converts with `?` (so `Error` itself does not implement it).
impl<E: std::error::Error> From<E> for Error {
    fn from(e: E) -> Self {
        Self::Failed(e.to_string())
    }
}

/// Checks that a slice argument has the expected length.
pub fn expect_len(what: &str, got: usize, want: usize) -> Result<()> {
    if got == want { Ok(()) } else { Err(Error::invalid(format!("{what} has {got} values, expected {want}"))) }
}
