//! `get_state` payloads: a 4-byte magic, a u32 version, then little-endian fields in a fixed
//! order. Readers check everything and fail with `Error::invalid` naming the field, never panic.

use augur_plugin::{Error, Result, Rng};

/// Builds a state payload.
pub struct StateWriter {
    buf: Vec<u8>,
}

impl StateWriter {
    pub fn new(magic: [u8; 4], version: u32) -> Self {
        let mut buf = Vec::with_capacity(256);
        buf.extend_from_slice(&magic);
        buf.extend_from_slice(&version.to_le_bytes());
        Self { buf }
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn bool(&mut self, v: bool) -> &mut Self {
        self.buf.push(v as u8);
        self
    }
    /// A length-prefixed f64 slice.
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// A length-prefixed f32 slice.
    pub fn f32s(&mut self, v: &[f32]) -> &mut Self {
        self.u32(v.len() as u32);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    pub fn rng(&mut self, r: &Rng) -> &mut Self {
        self.buf.extend_from_slice(&r.to_bytes());
        self
    }
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads a state payload written by [`StateWriter`].
#[derive(Debug)]
pub struct StateReader<'a> {
    rest: &'a [u8],
    what: &'static str,
}

impl<'a> StateReader<'a> {
    /// Checks the magic and version; `what` names the env in messages.
    pub fn new(bytes: &'a [u8], what: &'static str, magic: [u8; 4], version: u32) -> Result<Self> {
        if bytes.len() < 8 || bytes[..4] != magic {
            return Err(Error::invalid(format!(
                "{what} state: not a {what} state (bad header, {} bytes)",
                bytes.len()
            )));
        }
        let v = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
        if v != version {
            return Err(Error::invalid(format!("{what} state: version {v}, this plugin reads version {version}")));
        }
        Ok(Self { rest: &bytes[8..], what })
    }

    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8]> {
        if self.rest.len() < n {
            return Err(Error::invalid(format!("{} state: truncated at '{field}'", self.what)));
        }
        let (head, tail) = self.rest.split_at(n);
        self.rest = tail;
        Ok(head)
    }
    pub fn u32(&mut self, field: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4, field)?.try_into().unwrap()))
    }
    pub fn u64(&mut self, field: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8, field)?.try_into().unwrap()))
    }
    pub fn bool(&mut self, field: &str) -> Result<bool> {
        match self.take(1, field)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(Error::invalid(format!("{} state: '{field}' is {b}, not a bool", self.what))),
        }
    }
    /// A length-prefixed f64 slice that must have `expect` values and be finite.
    pub fn f64s(&mut self, field: &str, expect: usize) -> Result<Vec<f64>> {
        let n = self.u32(field)? as usize;
        if n != expect {
            return Err(Error::invalid(format!("{} state: '{field}' has {n} values, expected {expect}", self.what)));
        }
        let raw = self.take(n * 8, field)?;
        let v: Vec<f64> = raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(format!("{} state: '{field}' holds a non-finite value", self.what)));
        }
        Ok(v)
    }
    pub fn f32s(&mut self, field: &str, expect: usize) -> Result<Vec<f32>> {
        let n = self.u32(field)? as usize;
        if n != expect {
            return Err(Error::invalid(format!("{} state: '{field}' has {n} values, expected {expect}", self.what)));
        }
        let raw = self.take(n * 4, field)?;
        let v: Vec<f32> = raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(format!("{} state: '{field}' holds a non-finite value", self.what)));
        }
        Ok(v)
    }
    pub fn rng(&mut self, field: &str) -> Result<Rng> {
        Ok(Rng::from_bytes(self.take(32, field)?.try_into().unwrap()))
    }
    /// Fails unless every byte was read.
    pub fn finish(self) -> Result<()> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(Error::invalid(format!("{} state: {} unexpected trailing bytes", self.what, self.rest.len())))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let mut w = StateWriter::new(*b"TEST", 2);
        w.u32(7).f64s(&[1.5, -2.0]).f32s(&[0.25]).bool(true).rng(&Rng::new(3)).u64(9);
        let bytes = w.finish();
        let mut r = StateReader::new(&bytes, "test", *b"TEST", 2).unwrap();
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64s("b", 2).unwrap(), vec![1.5, -2.0]);
        assert_eq!(r.f32s("c", 1).unwrap(), vec![0.25]);
        assert!(r.bool("d").unwrap());
        assert_eq!(r.rng("e").unwrap(), Rng::new(3));
        assert_eq!(r.u64("f").unwrap(), 9);
        r.finish().unwrap();

        assert!(StateReader::new(&bytes, "test", *b"NOPE", 2).is_err());
        assert!(StateReader::new(&bytes, "test", *b"TEST", 3).unwrap_err().message().contains("version 2"));
        let mut r = StateReader::new(&bytes[..12], "test", *b"TEST", 2).unwrap();
        r.u32("a").unwrap();
        assert!(r.f64s("qpos", 2).unwrap_err().message().contains("qpos"));
        let mut r = StateReader::new(&bytes, "test", *b"TEST", 2).unwrap();
        r.u32("a").unwrap();
        assert!(r.f64s("qpos", 3).unwrap_err().message().contains("expected 3"));
    }
}
