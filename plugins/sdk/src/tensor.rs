//! Tensors as they cross the ABI: borrowed [`TensorRef`] views (batches, contexts) and owned
//! [`Tensor`]s (predictions), both contiguous row-major.

use crate::abi::{AugurDType, AugurNamedTensor, AugurStr, AugurTensor};
use crate::error::{Error, Result};

/// Owned tensor data.
#[derive(Clone, Debug, PartialEq)]
pub enum TensorData {
    F32(Vec<f32>),
    I64(Vec<i64>),
    /// 0 or 1 per element.
    Bool(Vec<u8>),
}

/// An owned tensor.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub shape: Vec<i64>,
    pub data: TensorData,
}

fn element_count(shape: &[i64]) -> Result<usize> {
    let mut n: usize = 1;
    for &d in shape {
        if d < 0 {
            return Err(Error::invalid(format!("negative dimension {d} in shape {shape:?}")));
        }
        n = n.checked_mul(d as usize).ok_or_else(|| Error::invalid(format!("shape {shape:?} overflows")))?;
    }
    Ok(n)
}

impl Tensor {
    pub fn f32(shape: Vec<i64>, data: Vec<f32>) -> Self {
        Self { shape, data: TensorData::F32(data) }
    }

    pub fn dtype(&self) -> AugurDType {
        match self.data {
            TensorData::F32(_) => AugurDType::F32,
            TensorData::I64(_) => AugurDType::I64,
            TensorData::Bool(_) => AugurDType::BOOL,
        }
    }

    fn bytes(&self) -> (*const core::ffi::c_void, usize) {
        match &self.data {
            TensorData::F32(v) => (v.as_ptr().cast(), v.len() * 4),
            TensorData::I64(v) => (v.as_ptr().cast(), v.len() * 8),
            TensorData::Bool(v) => (v.as_ptr().cast(), v.len()),
        }
    }

    /// The ABI view; valid while `self` lives and is not mutated.
    pub fn as_abi(&self) -> AugurTensor {
        let (data, byte_len) = self.bytes();
        AugurTensor { dtype: self.dtype(), ndim: self.shape.len() as u32, shape: self.shape.as_ptr(), data, byte_len }
    }

    pub fn view(&self) -> TensorRef<'_> {
        // A tensor built by the SDK is always consistent, so this cannot fail.
        // SAFETY: `as_abi` describes `self`'s own shape and data, which outlive the returned `TensorRef<'_>`.
        unsafe { TensorRef::from_abi(&self.as_abi()) }.expect("owned tensor is consistent")
    }

    pub fn as_f32(&self) -> Option<&[f32]> {
        match &self.data {
            TensorData::F32(v) => Some(v),
            _ => None,
        }
    }

    /// Copies a tensor that arrived through the ABI, checking its dtype and byte length.
    ///
    /// # Safety
    /// The view's pointers must be valid for the sizes it states.
    pub unsafe fn copy_from_abi(t: &AugurTensor) -> Result<Self> {
        // SAFETY: forwarded contract; the borrowed view is dropped once it has been copied into owned vectors.
        let view = unsafe { TensorRef::from_abi(t) }?;
        Ok(view.to_owned())
    }
}

/// A borrowed tensor, validated on construction.
#[derive(Clone, Copy, Debug)]
pub struct TensorRef<'a> {
    pub dtype: AugurDType,
    pub shape: &'a [i64],
    pub bytes: &'a [u8],
}

impl<'a> TensorRef<'a> {
    /// # Safety
    /// The view's pointers must be valid for `'a` and for the sizes it states.
    pub unsafe fn from_abi(t: &AugurTensor) -> Result<Self> {
        let size = t.dtype.size_of().ok_or_else(|| Error::invalid(format!("unknown dtype code {}", t.dtype.0)))?;
        let shape: &[i64] = if t.ndim == 0 {
            &[]
        } else if t.shape.is_null() {
            return Err(Error::invalid("null shape pointer"));
        } else {
            // SAFETY: non-null (checked) and `ndim` > 0; the caller guarantees `ndim` aligned, readable i64s for 'a.
            unsafe { core::slice::from_raw_parts(t.shape, t.ndim as usize) }
        };
        let n = element_count(shape)?;
        if n * size != t.byte_len {
            return Err(Error::invalid(format!(
                "shape {shape:?} of {} needs {} bytes, the view has {}",
                t.dtype.name(),
                n * size,
                t.byte_len
            )));
        }
        let bytes: &[u8] = if t.byte_len == 0 {
            &[]
        } else if t.data.is_null() {
            return Err(Error::invalid("null data pointer"));
        } else {
            if !(t.data as usize).is_multiple_of(size) {
                return Err(Error::invalid(format!("data pointer is not aligned for {}", t.dtype.name())));
            }
            // SAFETY: non-null (checked) and `byte_len` > 0; the caller guarantees `byte_len` readable bytes for 'a.
            unsafe { core::slice::from_raw_parts(t.data.cast(), t.byte_len) }
        };
        Ok(Self { dtype: t.dtype, shape, bytes })
    }

    pub fn len(&self) -> usize {
        self.bytes.len() / self.dtype.size_of().unwrap_or(1)
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    pub fn as_f32(&self) -> Result<&'a [f32]> {
        if self.dtype != AugurDType::F32 {
            return Err(Error::invalid(format!("expected f32, got {}", self.dtype.name())));
        }
        if self.bytes.is_empty() {
            return Ok(&[]);
        }
        if !(self.bytes.as_ptr() as usize).is_multiple_of(core::mem::align_of::<f32>())
            || !self.bytes.len().is_multiple_of(4)
        {
            return Err(Error::invalid(format!(
                "f32 tensor data must be 4-byte aligned and a multiple of 4 bytes ({} bytes given)",
                self.bytes.len()
            )));
        }
        // SAFETY: `bytes` is valid for 'a, non-empty, aligned for f32 and a whole number of f32s (checked above), and
        // every bit pattern is a valid f32.
        Ok(unsafe { core::slice::from_raw_parts(self.bytes.as_ptr().cast(), self.bytes.len() / 4) })
    }

    pub fn as_i64(&self) -> Result<&'a [i64]> {
        if self.dtype != AugurDType::I64 {
            return Err(Error::invalid(format!("expected i64, got {}", self.dtype.name())));
        }
        if self.bytes.is_empty() {
            return Ok(&[]);
        }
        if !(self.bytes.as_ptr() as usize).is_multiple_of(core::mem::align_of::<i64>())
            || !self.bytes.len().is_multiple_of(8)
        {
            return Err(Error::invalid(format!(
                "i64 tensor data must be 8-byte aligned and a multiple of 8 bytes ({} bytes given)",
                self.bytes.len()
            )));
        }
        // SAFETY: `bytes` is valid for 'a, non-empty, aligned for i64 and a whole number of i64s (checked above), and
        // every bit pattern is a valid i64.
        Ok(unsafe { core::slice::from_raw_parts(self.bytes.as_ptr().cast(), self.bytes.len() / 8) })
    }

    pub fn as_bool(&self) -> Result<&'a [u8]> {
        if self.dtype != AugurDType::BOOL {
            return Err(Error::invalid(format!("expected bool, got {}", self.dtype.name())));
        }
        Ok(self.bytes)
    }

    pub fn to_owned(&self) -> Tensor {
        let shape = self.shape.to_vec();
        let data = match self.dtype {
            AugurDType::F32 => TensorData::F32(self.as_f32().expect("dtype checked").to_vec()),
            AugurDType::I64 => TensorData::I64(self.as_i64().expect("dtype checked").to_vec()),
            _ => TensorData::Bool(self.bytes.to_vec()),
        };
        Tensor { shape, data }
    }
}

/// Named tensors passed to `train_step`, `act` and `predict`.
#[derive(Clone, Debug, Default)]
pub struct Batch<'a> {
    pub fields: Vec<(&'a str, TensorRef<'a>)>,
}

impl<'a> Batch<'a> {
    /// # Safety
    /// `fields` points to `count` valid named tensors that outlive `'a`.
    pub unsafe fn from_abi(fields: *const AugurNamedTensor, count: usize) -> Result<Self> {
        if count == 0 {
            return Ok(Self::default());
        }
        if fields.is_null() {
            return Err(Error::invalid("null field array"));
        }
        // SAFETY: non-null (checked) and `count` > 0; the caller guarantees `count` named tensors valid for 'a.
        let raw = unsafe { core::slice::from_raw_parts(fields, count) };
        let mut out = Vec::with_capacity(count);
        for f in raw {
            // SAFETY: each field's name is lent with the array for 'a (this function's contract).
            let name = std::str::from_utf8(unsafe { f.name.as_bytes() })
                .map_err(|_| Error::invalid("a field name is not UTF-8"))?;
            // SAFETY: the caller guarantees each field's shape and data pointers are valid for 'a; `from_abi` checks
            // the rest.
            let t = unsafe { TensorRef::from_abi(&f.tensor) }
                .map_err(|e| Error::invalid(format!("field '{name}': {e}")))?;
            out.push((name, t));
        }
        Ok(Self { fields: out })
    }

    pub fn get(&self, name: &str) -> Result<TensorRef<'a>> {
        self.fields.iter().find(|(n, _)| *n == name).map(|(_, t)| *t).ok_or_else(|| {
            let have: Vec<&str> = self.fields.iter().map(|(n, _)| *n).collect();
            Error::invalid(format!("missing field '{name}' (the batch has {have:?})"))
        })
    }

    /// The f32 field `name`, checked against `shape` (use -1 for "any").
    pub fn f32(&self, name: &str, shape: &[i64]) -> Result<&'a [f32]> {
        let t = self.get(name)?;
        let ok = t.shape.len() == shape.len() && t.shape.iter().zip(shape).all(|(&g, &w)| w < 0 || g == w);
        if !ok {
            return Err(Error::invalid(format!(
                "field '{name}' has shape {:?}, expected {shape:?} (-1 = any)",
                t.shape
            )));
        }
        t.as_f32().map_err(|e| Error::invalid(format!("field '{name}': {e}")))
    }
}

/// Builds ABI views of named owned tensors; keep `names` and `tensors` alive while in use.
pub fn named_views(items: &[(String, Tensor)]) -> Vec<AugurNamedTensor> {
    items.iter().map(|(n, t)| AugurNamedTensor { name: AugurStr::from_str(n), tensor: t.as_abi() }).collect()
}
