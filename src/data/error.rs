//! The one error type of the data layer. Every message names the file and, where there is one,
//! the key (an HDF5 dataset path, a JSON field, a batch field).

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, without the location.
#[derive(Clone, Debug, PartialEq)]
pub enum DataErrorKind {
    /// The file or folder could not be read (missing, permissions, ...).
    Io(String),
    /// Not an HDF5 file at all, or truncated / corrupt HDF5 structures.
    Format(String),
    /// A required key is absent.
    MissingKey,
    /// Two arrays that must have one row per transition disagree.
    LengthMismatch { expected: usize, found: usize, against: String },
    /// A shape or dimension is wrong (for the layout, or for the chosen env's spec).
    Shape(String),
    /// A dtype this loader cannot turn into the wanted values.
    Dtype(String),
    /// A NaN or infinite value; `index` is the flat element index of the first one.
    NonFinite { index: usize, row: usize, value: f64 },
    /// A bad configuration (sampler, field specs, segmentation, ...).
    Config(String),
}

/// A data-layer error: the file, the key (if any), and what was wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    pub file: PathBuf,
    pub key: Option<String>,
    pub kind: DataErrorKind,
}

pub type Result<T> = std::result::Result<T, DataError>;

impl DataError {
    pub fn new(file: &Path, key: Option<&str>, kind: DataErrorKind) -> Self {
        Self { file: file.to_path_buf(), key: key.map(str::to_owned), kind }
    }
    pub fn io(file: &Path, e: impl fmt::Display) -> Self {
        Self::new(file, None, DataErrorKind::Io(e.to_string()))
    }
    pub fn format(file: &Path, key: Option<&str>, msg: impl Into<String>) -> Self {
        Self::new(file, key, DataErrorKind::Format(msg.into()))
    }
    pub fn missing(file: &Path, key: &str) -> Self {
        Self::new(file, Some(key), DataErrorKind::MissingKey)
    }
    pub fn shape(file: &Path, key: Option<&str>, msg: impl Into<String>) -> Self {
        Self::new(file, key, DataErrorKind::Shape(msg.into()))
    }
    pub fn dtype(file: &Path, key: &str, msg: impl Into<String>) -> Self {
        Self::new(file, Some(key), DataErrorKind::Dtype(msg.into()))
    }
    pub fn config(file: &Path, key: Option<&str>, msg: impl Into<String>) -> Self {
        Self::new(file, key, DataErrorKind::Config(msg.into()))
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(k) = &self.key {
            write!(f, ": key '{k}'")?;
        }
        match &self.kind {
            DataErrorKind::Io(m) => write!(f, ": cannot read: {m}"),
            DataErrorKind::Format(m) => write!(f, ": not a readable HDF5 file (truncated or corrupt?): {m}"),
            DataErrorKind::MissingKey => write!(f, ": missing"),
            DataErrorKind::LengthMismatch { expected, found, against } => {
                write!(f, ": has {found} rows, but '{against}' has {expected}")
            }
            DataErrorKind::Shape(m) => write!(f, ": wrong shape: {m}"),
            DataErrorKind::Dtype(m) => write!(f, ": unsupported dtype: {m}"),
            DataErrorKind::NonFinite { index, row, value } => {
                write!(f, ": non-finite value {value} at element {index} (row {row}); first bad index shown")
            }
            DataErrorKind::Config(m) => write!(f, ": {m}"),
        }
    }
}

impl std::error::Error for DataError {}
