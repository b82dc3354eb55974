//! Thin helpers over `hdf5-reader`: open with clear errors, read any numeric dataset as f32 / f64
//! / 0-1 flags (D4RL stores booleans as HDF5 enums of int8), describe dtypes, walk keys.

use super::error::{DataError, Result};
use hdf5_reader::{ByteOrder, Dataset as H5Dataset, Datatype, Hdf5File};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

/// Runs a reader call, turning a panic inside the HDF5 decoder (should there be one on a corrupt
/// file) into a format error instead of taking the host down.
pub(crate) fn guard<T>(file: &Path, key: Option<&str>, f: impl FnOnce() -> Result<T>) -> Result<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(_) => Err(DataError::format(file, key, "the HDF5 decoder failed on this data")),
    }
}

const MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// Opens an HDF5 file, distinguishing "cannot read", "not HDF5" and "corrupt".
pub fn open(path: &Path) -> Result<Hdf5File> {
    let meta = std::fs::metadata(path).map_err(|e| DataError::io(path, e))?;
    if meta.is_dir() {
        return Err(DataError::io(path, "is a folder, expected an HDF5 file"));
    }
    // The signature may sit at 0, 512, 1024, ... (user block); D4RL and Minari files have it at 0.
    let mut head = [0u8; 8];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
        let n = f.read(&mut head).map_err(|e| DataError::io(path, e))?;
        if n < 8 || &head != MAGIC {
            if meta.len() < 8 {
                return Err(DataError::format(path, None, format!("only {} bytes, no HDF5 signature", meta.len())));
            }
            // Let the decoder look for a user-block offset signature; if it fails, say "not HDF5".
            return guard(path, None, || {
                Hdf5File::open(path)
                    .map_err(|_| DataError::format(path, None, "no HDF5 signature (this is not an HDF5 file)"))
            });
        }
    }
    guard(path, None, || Hdf5File::open(path).map_err(|e| DataError::format(path, None, e.to_string())))
}

/// Maps a decoder error to a format error at `key`.
pub(crate) fn fe<'a, E: std::fmt::Display>(path: &'a Path, key: Option<&'a str>) -> impl Fn(E) -> DataError + 'a {
    move |e| DataError::format(path, key, e.to_string())
}

/// Names of the sub-groups and datasets of the group at `group` ("" = root); `None` if there is
/// no such group.
pub fn members(file: &Hdf5File, path: &Path, group: &str) -> Result<Option<(Vec<String>, Vec<String>)>> {
    let key = if group.is_empty() { "/" } else { group };
    guard(path, Some(key), || {
        if group.is_empty() {
            let g = file.root_group().map_err(fe(path, Some(key)))?;
            return g.member_names().map(Some).map_err(fe(path, Some(key)));
        }
        let (parent, name) = group.rsplit_once('/').unwrap_or(("", group));
        match members(file, path, parent)? {
            Some((groups, _)) if groups.iter().any(|g| g == name) => {}
            _ => return Ok(None),
        }
        let g = file.group(group).map_err(fe(path, Some(key)))?;
        g.member_names().map(Some).map_err(fe(path, Some(key)))
    })
}

pub fn dataset(file: &Hdf5File, path: &Path, key: &str) -> Result<Option<H5Dataset>> {
    let (parent, name) = key.rsplit_once('/').unwrap_or(("", key));
    let Some((groups, dsets)) = members(file, path, parent)? else { return Ok(None) };
    if !dsets.iter().any(|d| d == name) {
        if groups.iter().any(|g| g == name) {
            return Err(DataError::shape(path, Some(key), "is a group, expected a dataset"));
        }
        return Ok(None);
    }
    guard(path, Some(key), || file.dataset(key).map(Some).map_err(fe(path, Some(key))))
}

pub fn require(file: &Hdf5File, path: &Path, key: &str) -> Result<H5Dataset> {
    dataset(file, path, key)?.ok_or_else(|| DataError::missing(path, key))
}

pub fn shape(ds: &H5Dataset) -> Vec<usize> {
    ds.shape().iter().map(|&d| d as usize).collect()
}

/// A short dtype name: `f32`, `f64`, `i8`, `u8`, `bool` (enum {FALSE, TRUE}), `enum(i8)`, ...
pub fn dtype_name(dt: &Datatype) -> String {
    match dt {
        Datatype::FloatingPoint { size, .. } => format!("f{}", *size as u32 * 8),
        Datatype::FixedPoint { size, signed, .. } => format!("{}{}", if *signed { "i" } else { "u" }, *size as u32 * 8),
        Datatype::Enum { base, members } => {
            let names: Vec<&str> = members.iter().map(|m| m.name.as_str()).collect();
            if names.len() == 2 && names.contains(&"FALSE") && names.contains(&"TRUE") {
                "bool".into()
            } else {
                format!("enum({})", dtype_name(base))
            }
        }
        Datatype::Bitfield { size, .. } => format!("bitfield{}", *size as u32 * 8),
        Datatype::String { .. } => "string".into(),
        Datatype::Compound { .. } => "compound".into(),
        Datatype::Array { base, dims } => format!("array{dims:?}<{}>", dtype_name(base)),
        Datatype::VarLen { .. } => "vlen".into(),
        Datatype::Opaque { .. } => "opaque".into(),
        Datatype::Reference { .. } => "reference".into(),
    }
}

#[derive(Clone, Copy)]
enum Num {
    F { size: u8, le: bool },
    I { size: u8, signed: bool, le: bool },
}

fn numeric(dt: &Datatype) -> Option<Num> {
    match dt {
        Datatype::FloatingPoint { size, byte_order } if *size == 4 || *size == 8 => {
            Some(Num::F { size: *size, le: *byte_order == ByteOrder::LittleEndian })
        }
        Datatype::FixedPoint { size, signed, byte_order } if matches!(size, 1 | 2 | 4 | 8) => {
            Some(Num::I { size: *size, signed: *signed, le: *byte_order == ByteOrder::LittleEndian })
        }
        Datatype::Bitfield { size, byte_order } if matches!(size, 1 | 2 | 4 | 8) => {
            Some(Num::I { size: *size, signed: false, le: *byte_order == ByteOrder::LittleEndian })
        }
        Datatype::Enum { base, .. } => numeric(base),
        _ => None,
    }
}

fn decode<T>(bytes: &[u8], num: Num, conv_f: impl Fn(f64) -> T, conv_i: impl Fn(i128) -> T) -> Vec<T> {
    fn arr<const N: usize>(c: &[u8], le: bool) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(c);
        if !le {
            a.reverse();
        }
        a
    }
    match num {
        Num::F { size: 4, le } => {
            bytes.chunks_exact(4).map(|c| conv_f(f32::from_le_bytes(arr::<4>(c, le)) as f64)).collect()
        }
        Num::F { le, .. } => bytes.chunks_exact(8).map(|c| conv_f(f64::from_le_bytes(arr::<8>(c, le)))).collect(),
        Num::I { size, signed, le } => {
            let s = size as usize;
            bytes
                .chunks_exact(s)
                .map(|c| {
                    let mut a = [0u8; 16];
                    for i in 0..s {
                        a[i] = if le { c[i] } else { c[s - 1 - i] };
                    }
                    if signed && c[if le { s - 1 } else { 0 }] & 0x80 != 0 {
                        for b in a.iter_mut().skip(s) {
                            *b = 0xff;
                        }
                    }
                    conv_i(i128::from_le_bytes(a))
                })
                .collect()
        }
    }
}

fn raw(ds: &H5Dataset, path: &Path, key: &str) -> Result<Vec<u8>> {
    guard(path, Some(key), || ds.read_raw_bytes().map_err(|e| DataError::format(path, Some(key), e.to_string())))
}

fn num_of(ds: &H5Dataset, path: &Path, key: &str) -> Result<Num> {
    numeric(ds.dtype()).ok_or_else(|| {
        DataError::dtype(path, key, format!("{} (expected a float, integer or boolean)", dtype_name(ds.dtype())))
    })
}

/// Reads a numeric dataset as f32 (f64 values are rounded; integers and bools converted).
pub fn read_f32(ds: &H5Dataset, path: &Path, key: &str) -> Result<Vec<f32>> {
    let num = num_of(ds, path, key)?;
    if let Num::F { size: 4, le: true } = num {
        // Fast path: chunk-parallel decode straight into f32.
        let arr = guard(path, Some(key), || {
            ds.read_array_parallel::<f32>().map_err(|e| DataError::format(path, Some(key), e.to_string()))
        })?;
        let (v, off) = arr.into_raw_vec_and_offset();
        if off.unwrap_or(0) == 0 {
            return Ok(v);
        }
        return Ok(v[off.unwrap_or(0)..].to_vec());
    }
    let bytes = raw(ds, path, key)?;
    Ok(decode(&bytes, num, |x| x as f32, |x| x as f32))
}

/// Reads a numeric dataset as f64 (exact for f32/f64 and integers up to 2^53).
pub fn read_f64(ds: &H5Dataset, path: &Path, key: &str) -> Result<Vec<f64>> {
    let num = num_of(ds, path, key)?;
    let bytes = raw(ds, path, key)?;
    Ok(decode(&bytes, num, |x| x, |x| x as f64))
}

/// Reads a boolean-like dataset (enum bool, integers, floats) as 0/1 (non-zero → 1).
pub fn read_flags(ds: &H5Dataset, path: &Path, key: &str) -> Result<Vec<u8>> {
    let num = num_of(ds, path, key)?;
    let bytes = raw(ds, path, key)?;
    if let Num::I { size: 1, .. } = num {
        return Ok(bytes.into_iter().map(|b| (b != 0) as u8).collect());
    }
    Ok(decode(&bytes, num, |x| (x != 0.0) as u8, |x| (x != 0) as u8))
}

/// One key of a file, for `augur dataset info`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct KeyInfo {
    pub key: String,
    pub shape: Vec<usize>,
    pub dtype: String,
    /// Chunk shape and filters ("gzip", "shuffle", ...), where known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chunks: Option<Vec<u32>>,
}

/// Lists every dataset under `group` (recursively), paths relative to the file root. At most
/// `limit_groups` sub-groups are walked per group (Minari files have thousands of episode groups).
pub fn walk(file: &Hdf5File, group: &str, path: &Path, limit_groups: usize, out: &mut Vec<KeyInfo>) -> Result<()> {
    let Some((groups, dsets)) = members(file, path, group)? else { return Ok(()) };
    for d in dsets {
        let key = join(group, &d);
        let ds = guard(path, Some(&key), || file.dataset(&key).map_err(fe(path, Some(&key))))?;
        out.push(KeyInfo { shape: shape(&ds), dtype: dtype_name(ds.dtype()), chunks: ds.chunks(), key });
    }
    for g in groups.iter().take(limit_groups) {
        walk(file, &join(group, g), path, limit_groups, out)?;
    }
    Ok(())
}

pub fn join(prefix: &str, name: &str) -> String {
    let name = name.rsplit('/').next().unwrap_or(name);
    if prefix.is_empty() { name.to_string() } else { format!("{prefix}/{name}") }
}

/// Fails with the first non-finite value's index.
pub fn check_finite32(values: &[f32], row_len: usize, path: &Path, key: &str) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(DataError::new(
            path,
            Some(key),
            super::error::DataErrorKind::NonFinite { index: i, row: i / row_len.max(1), value: values[i] as f64 },
        ));
    }
    Ok(())
}

pub fn check_finite64(values: &[f64], path: &Path, key: &str) -> Result<()> {
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(DataError::new(
            path,
            Some(key),
            super::error::DataErrorKind::NonFinite { index: i, row: i, value: values[i] },
        ));
    }
    Ok(())
}
