//! Host-owned buffers behind the ABI's callback structs, and the plugin-side helpers that use
//! them. The host and the SDK thunks share this one implementation.

use crate::abi::{AugurMetricSink, AugurReader, AugurStr, AugurTensor, AugurTensorSink, AugurWriter};
use crate::tensor::Tensor;
use core::ffi::c_void;

/// A growable byte buffer that plugins write into through an [`AugurWriter`].
#[derive(Default, Debug)]
pub struct VecWriter {
    pub buf: Vec<u8>,
}

unsafe extern "C" fn vec_writer_write(ctx: *mut c_void, ptr: *const u8, len: usize) {
    if ctx.is_null() || (ptr.is_null() && len > 0) {
        return;
    }
    // SAFETY: `ctx` (non-null) is the `VecWriter` whose `as_abi` built this writer; its owner keeps it alive and
    // untouched during the call, and the [same thread] rule rules out concurrent writes, so this `&mut` is unique.
    let this = unsafe { &mut *(ctx as *mut VecWriter) };
    if len > 0 {
        // SAFETY: `ptr` is non-null and `len` > 0 (checked above); the writer contract lends `len` readable bytes for
        // the duration of this call, and they are copied before it returns.
        this.buf.extend_from_slice(unsafe { core::slice::from_raw_parts(ptr, len) });
    }
}

impl VecWriter {
    pub fn new() -> Self {
        Self::default()
    }
    /// The ABI view; valid while `self` is neither moved nor dropped.
    pub fn as_abi(&mut self) -> AugurWriter {
        AugurWriter { ctx: self as *mut Self as *mut c_void, write: vec_writer_write }
    }
    pub fn into_string_lossy(self) -> String {
        String::from_utf8(self.buf).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned())
    }
    pub fn clear(&mut self) {
        self.buf.clear();
    }
}

/// A reader over a byte slice behind an [`AugurReader`].
pub struct SliceReader<'a> {
    pub data: &'a [u8],
}

unsafe extern "C" fn slice_reader_read(ctx: *mut c_void, buf: *mut u8, cap: usize) -> i64 {
    if ctx.is_null() || buf.is_null() {
        return -1;
    }
    // SAFETY: `ctx` (non-null) is the `SliceReader` whose `as_abi` built this reader; it is alive and unborrowed
    // while the plugin's call runs, and [same thread] rules out concurrent reads.
    let this = unsafe { &mut *(ctx as *mut SliceReader) };
    let n = cap.min(this.data.len());
    // SAFETY: `buf` is non-null and the caller lends `cap` writable bytes of its own (disjoint from the host's
    // `data`); `n` <= `cap` and `n` <= `data.len()`.
    unsafe { core::ptr::copy_nonoverlapping(this.data.as_ptr(), buf, n) };
    this.data = &this.data[n..];
    n as i64
}

impl<'a> SliceReader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }
    pub fn as_abi(&mut self) -> AugurReader {
        AugurReader { ctx: self as *mut Self as *mut c_void, read: slice_reader_read }
    }
}

/// Collects metrics from `train_step`.
#[derive(Default, Debug)]
pub struct MetricCollector {
    pub metrics: Vec<(String, f64)>,
}

unsafe extern "C" fn metric_put(ctx: *mut c_void, name: AugurStr, value: f64) {
    if ctx.is_null() {
        return;
    }
    // SAFETY: `ctx` (non-null) is the `MetricCollector` whose `as_abi` built this sink, alive and unborrowed during
    // the call; [same thread] means no concurrent `put`.
    let this = unsafe { &mut *(ctx as *mut MetricCollector) };
    // SAFETY: the sink contract lends `name` (ptr + len, null only when empty) for this call; it is copied here.
    this.metrics.push((unsafe { name.to_string_lossy() }, value));
}

impl MetricCollector {
    pub fn as_abi(&mut self) -> AugurMetricSink {
        AugurMetricSink { ctx: self as *mut Self as *mut c_void, put: metric_put }
    }
}

/// Collects named tensors from `predict`, copying them. Malformed tensors are recorded as errors.
#[derive(Default, Debug)]
pub struct TensorCollector {
    pub tensors: Vec<(String, Tensor)>,
    pub errors: Vec<String>,
}

unsafe extern "C" fn tensor_put(ctx: *mut c_void, name: AugurStr, tensor: *const AugurTensor) {
    if ctx.is_null() {
        return;
    }
    // SAFETY: `ctx` (non-null) is the `TensorCollector` whose `as_abi` built this sink, alive and unborrowed during
    // the call; [same thread] means no concurrent `put`.
    let this = unsafe { &mut *(ctx as *mut TensorCollector) };
    // SAFETY: the sink contract lends `name` (ptr + len, null only when empty) for this call; it is copied here.
    let name = unsafe { name.to_string_lossy() };
    if tensor.is_null() {
        this.errors.push(format!("tensor '{name}' is a null pointer"));
        return;
    }
    // SAFETY: `tensor` is non-null (checked above) and, with its shape and data, lent by the plugin for this call;
    // `copy_from_abi` checks dtype, sizes, nulls and alignment and copies before returning.
    match unsafe { Tensor::copy_from_abi(&*tensor) } {
        Ok(t) => this.tensors.push((name, t)),
        Err(e) => this.errors.push(format!("tensor '{name}': {e}")),
    }
}

impl TensorCollector {
    pub fn as_abi(&mut self) -> AugurTensorSink {
        AugurTensorSink { ctx: self as *mut Self as *mut c_void, put: tensor_put }
    }
}

// ---- plugin side: writing through the host's callbacks ----

/// Writes `bytes` to a host writer; a null writer is ignored.
///
/// # Safety
/// `w` is null or points to a valid writer for the duration of the call.
pub unsafe fn write_to(w: *const AugurWriter, bytes: &[u8]) {
    // SAFETY: the caller guarantees `w` is null or points to a valid writer for this call (this function's contract).
    if let Some(w) = unsafe { w.as_ref() } {
        // SAFETY: a host writer takes its own `ctx` and a borrowed buffer (`bytes`, valid for its length); we call
        // it on the thread and during the call that lent `w` ([same thread]), and it copies, keeping no pointer.
        unsafe { (w.write)(w.ctx, bytes.as_ptr(), bytes.len()) };
    }
}

/// `std::io::Write` over a host writer, for streaming `save`. The pointer is private: only the
/// SDK's thunks build one, around the writer the host lent for that call.
pub struct AbiWrite(*const AugurWriter);

impl AbiWrite {
    /// # Safety
    /// `out` is null or a host writer valid for the current ABI call, and the value is used only
    /// on this thread during that call.
    pub(crate) unsafe fn new(out: *const AugurWriter) -> Self {
        Self(out)
    }
}

impl std::io::Write for AbiWrite {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        // SAFETY: the SDK builds `AbiWrite` only in the `save` thunk, around the host's `out` (null or valid for that
        // call); `save` gets it as a `&mut dyn Write`, which is not `Send`, so it stays on the calling thread.
        unsafe { write_to(self.0, buf) };
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// `std::io::Read` over a host reader, for streaming `load`. The pointer is private, as for
/// [`AbiWrite`].
pub struct AbiRead(*const AugurReader);

impl AbiRead {
    /// # Safety
    /// `input` is null or a host reader valid for the current ABI call, and the value is used
    /// only on this thread during that call.
    pub(crate) unsafe fn new(input: *const AugurReader) -> Self {
        Self(input)
    }
}

impl std::io::Read for AbiRead {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        // SAFETY: the SDK builds `AbiRead` only in the `load` thunk, around the host's `input` (null or valid for that
        // call); `&mut dyn Read` is not `Send`, so this runs on the calling thread, inside that call.
        let Some(r) = (unsafe { self.0.as_ref() }) else {
            return Err(std::io::Error::other("null reader"));
        };
        // SAFETY: `r` is the host's reader for the current call ([same thread]); `buf` is `buf.len()` writable bytes
        // that outlive the call, and the count it returns is clamped to that length below.
        let n = unsafe { (r.read)(r.ctx, buf.as_mut_ptr(), buf.len()) };
        if n < 0 {
            Err(std::io::Error::other("host reader reported an I/O error"))
        } else {
            Ok((n as usize).min(buf.len()))
        }
    }
}
