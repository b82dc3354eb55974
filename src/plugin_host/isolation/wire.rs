//! The byte format between the host and an isolated plugin process: length-prefixed frames of
//! little-endian fields. Small and allocation-light, since every env step crosses it twice.

use augur_plugin::{Tensor, TensorData};
use std::io::{self, Read, Write};

/// Frames above this size are refused: no request or answer of a sane plugin comes near it.
const MAX_FRAME: usize = 1 << 31;

/// Builds one frame; the 4-byte length prefix is filled in by [`Frame::finish`].
pub struct Frame {
    pub buf: Vec<u8>,
}

impl Frame {
    pub fn new(tag: u8) -> Self {
        let mut buf = Vec::with_capacity(256);
        buf.extend_from_slice(&[0, 0, 0, 0, tag]);
        Self { buf }
    }
    pub fn u8(mut self, v: u8) -> Self {
        self.buf.push(v);
        self
    }
    pub fn u32(mut self, v: u32) -> Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn i32(self, v: i32) -> Self {
        self.u32(v as u32)
    }
    pub fn u64(mut self, v: u64) -> Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f64(self, v: f64) -> Self {
        self.u64(v.to_bits())
    }
    pub fn bytes(mut self, v: &[u8]) -> Self {
        self.buf.extend_from_slice(&(v.len() as u64).to_le_bytes());
        self.buf.extend_from_slice(v);
        self
    }
    pub fn str(self, v: &str) -> Self {
        self.bytes(v.as_bytes())
    }
    pub fn f32s(mut self, v: &[f32]) -> Self {
        self.buf.extend_from_slice(&(v.len() as u64).to_le_bytes());
        self.buf.reserve(v.len() * 4);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    pub fn tensors(mut self, ts: &[(String, Tensor)]) -> Self {
        self = self.u32(ts.len() as u32);
        for (name, t) in ts {
            self = self.str(name).u32(t.shape.len() as u32);
            for d in &t.shape {
                self = self.u64(*d as u64);
            }
            self = match &t.data {
                TensorData::F32(v) => self.u8(0).f32s(v),
                TensorData::I64(v) => {
                    let mut f = self.u8(1).u64(v.len() as u64);
                    for x in v {
                        f.buf.extend_from_slice(&x.to_le_bytes());
                    }
                    f
                }
                TensorData::Bool(v) => self.u8(2).bytes(v),
            };
        }
        self
    }
    /// Sets the length prefix and writes the frame in one call.
    pub fn send(mut self, w: &mut impl Write) -> io::Result<()> {
        let len = (self.buf.len() - 4) as u32;
        self.buf[..4].copy_from_slice(&len.to_le_bytes());
        w.write_all(&self.buf)?;
        w.flush()
    }
}

/// Reads one frame's payload (tag first) into `buf`.
pub fn recv(r: &mut impl Read, buf: &mut Vec<u8>) -> io::Result<()> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len)?;
    let len = u32::from_le_bytes(len) as usize;
    if len == 0 || len > MAX_FRAME {
        return Err(io::Error::new(io::ErrorKind::InvalidData, format!("bad frame length {len}")));
    }
    buf.resize(len, 0);
    r.read_exact(buf)
}

/// Reads fields in order from a received payload; running out is an error, never a panic.
pub struct Fields<'a> {
    data: &'a [u8],
}

pub type WireResult<T> = Result<T, String>;

impl<'a> Fields<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }
    fn take(&mut self, n: usize) -> WireResult<&'a [u8]> {
        if self.data.len() < n {
            return Err(format!("truncated message: wanted {n} more bytes, {} left", self.data.len()));
        }
        let (head, rest) = self.data.split_at(n);
        self.data = rest;
        Ok(head)
    }
    pub fn u8(&mut self) -> WireResult<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> WireResult<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    pub fn i32(&mut self) -> WireResult<i32> {
        Ok(self.u32()? as i32)
    }
    pub fn u64(&mut self) -> WireResult<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    pub fn f64(&mut self) -> WireResult<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn len(&mut self, elem: usize) -> WireResult<usize> {
        let n = self.u64()? as usize;
        if n.checked_mul(elem).is_none_or(|b| b > self.data.len()) {
            return Err(format!("truncated message: {n} elements of {elem} bytes do not fit"));
        }
        Ok(n)
    }
    pub fn bytes(&mut self) -> WireResult<&'a [u8]> {
        let n = self.len(1)?;
        self.take(n)
    }
    pub fn str(&mut self) -> WireResult<String> {
        String::from_utf8(self.bytes()?.to_vec()).map_err(|_| "a string is not UTF-8".to_string())
    }
    pub fn f32s_into(&mut self, out: &mut [f32]) -> WireResult<()> {
        let n = self.len(4)?;
        if n != out.len() {
            return Err(format!("{n} values where {} were expected", out.len()));
        }
        for (o, c) in out.iter_mut().zip(self.take(n * 4)?.chunks_exact(4)) {
            *o = f32::from_le_bytes(c.try_into().expect("4 bytes"));
        }
        Ok(())
    }
    pub fn f32s(&mut self) -> WireResult<Vec<f32>> {
        let n = self.len(4)?;
        Ok(self.take(n * 4)?.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect())
    }
    pub fn tensors(&mut self) -> WireResult<Vec<(String, Tensor)>> {
        let count = self.u32()? as usize;
        let mut out = Vec::with_capacity(count.min(64));
        for _ in 0..count {
            let name = self.str()?;
            let ndim = self.u32()? as usize;
            if ndim > 16 {
                return Err(format!("tensor '{name}' has {ndim} dimensions"));
            }
            let shape = (0..ndim).map(|_| self.u64().map(|d| d as i64)).collect::<WireResult<Vec<i64>>>()?;
            let data = match self.u8()? {
                0 => TensorData::F32(self.f32s()?),
                1 => {
                    let n = self.len(8)?;
                    TensorData::I64(
                        self.take(n * 8)?
                            .chunks_exact(8)
                            .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
                            .collect(),
                    )
                }
                2 => TensorData::Bool(self.bytes()?.to_vec()),
                d => return Err(format!("tensor '{name}' has unknown dtype code {d}")),
            };
            out.push((name, Tensor { shape, data }));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip_and_truncation_is_an_error() {
        let t = vec![
            ("states".to_string(), Tensor::f32(vec![1, 2], vec![1.5, -2.0])),
            ("mask".to_string(), Tensor { shape: vec![2], data: TensorData::Bool(vec![0, 1]) }),
            ("t".to_string(), Tensor { shape: vec![1], data: TensorData::I64(vec![-7]) }),
        ];
        let f = Frame::new(9).u64(42).f64(0.25).str("héllo").f32s(&[1.0, f32::NAN]).tensors(&t);
        let mut wire = Vec::new();
        f.send(&mut wire).unwrap();
        let mut payload = Vec::new();
        recv(&mut wire.as_slice(), &mut payload).unwrap();
        let mut r = Fields::new(&payload);
        assert_eq!(r.u8().unwrap(), 9);
        assert_eq!(r.u64().unwrap(), 42);
        assert_eq!(r.f64().unwrap(), 0.25);
        assert_eq!(r.str().unwrap(), "héllo");
        let xs = r.f32s().unwrap();
        assert_eq!(xs[0], 1.0);
        assert!(xs[1].is_nan());
        assert_eq!(r.tensors().unwrap(), t);
        assert!(r.u8().is_err());
        // A length that claims more than the frame holds is refused, not allocated.
        let bad = Frame::new(1).u64(u64::MAX / 2);
        let mut r = Fields::new(&bad.buf[5..]);
        assert!(r.f32s().unwrap_err().contains("truncated"));
    }
}
