//! TensorBoard event files: a scalar-only writer and a reader (TFRecord framing with masked CRC-32C around `Event` protobufs, the format TensorBoard reads).
//!
//! A file is a sequence of TFRecord frames:
//!
//! ```text
//! u64 length (little-endian) | u32 masked_crc32c(length bytes) | data[length] | u32 masked_crc32c(data)
//! ```
//!
//! where `masked_crc32c(b) = rotate_right(crc32c(b), 15) + 0xa282ead8` (wrapping) and `data` is a
//! serialised `tensorflow.Event` protobuf. Only the fields augur needs are encoded:
//!
//! ```text
//! Event   { double wall_time = 1; int64 step = 2; oneof what { string file_version = 3; Summary summary = 5; } }
//! Summary { repeated Value value = 1; }
//! Value   { string tag = 1; float simple_value = 2; }
//! ```
//!
//! The first record carries `file_version: "brain.Event:2"`; the file is named
//! `events.out.tfevents.<unix_ts>.<hostname>` (with `.<pid>.<n>` appended if that name is taken).
//! This module depends on nothing else in the crate.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The `file_version` of the first record.
pub const FILE_VERSION: &str = "brain.Event:2";
/// Every event file's name starts with this.
pub const FILE_PREFIX: &str = "events.out.tfevents.";

const CRC32C_POLY_REFLECTED: u32 = 0x82F6_3B78;

const fn crc32c_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { (c >> 1) ^ CRC32C_POLY_REFLECTED } else { c >> 1 };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

static CRC32C_TABLE: [u32; 256] = crc32c_table();

/// CRC-32C (Castagnoli, reflected, init and final xor `0xFFFFFFFF`).
pub fn crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc = CRC32C_TABLE[((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
    }
    !crc
}

/// TFRecord's masked CRC-32C.
pub fn masked_crc32c(data: &[u8]) -> u32 {
    crc32c(data).rotate_right(15).wrapping_add(0xA282_EAD8)
}

// ---------------------------------------------------------------------------------------------
// Protobuf encoding (the handful of wire types the Event proto needs).

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn put_key(out: &mut Vec<u8>, field: u32, wire: u8) {
    put_varint(out, ((field as u64) << 3) | wire as u64);
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_key(out, field, 2);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// `Event` bytes with `wall_time`, `step` and either `file_version` or one scalar summary value.
fn encode_event(wall_time: f64, step: i64, what: What<'_>) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    put_key(&mut out, 1, 1);
    out.extend_from_slice(&wall_time.to_le_bytes());
    if step != 0 {
        put_key(&mut out, 2, 0);
        put_varint(&mut out, step as u64); // int64: two's complement as a 64-bit varint
    }
    match what {
        What::FileVersion(v) => put_bytes(&mut out, 3, v.as_bytes()),
        What::Scalar(tag, value) => {
            let mut val = Vec::with_capacity(tag.len() + 8);
            put_bytes(&mut val, 1, tag.as_bytes());
            put_key(&mut val, 2, 5);
            val.extend_from_slice(&value.to_le_bytes());
            let mut summary = Vec::with_capacity(val.len() + 2);
            put_bytes(&mut summary, 1, &val);
            put_bytes(&mut out, 5, &summary);
        }
    }
    out
}

enum What<'a> {
    FileVersion(&'a str),
    Scalar(&'a str, f32),
}

/// One TFRecord frame around `data`.
fn frame(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    out
}

fn now_secs() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

fn hostname() -> String {
    let raw = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_default();
    let clean: String = raw
        .trim()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' || c == '_' { c } else { '_' })
        .collect();
    if clean.is_empty() { "localhost".into() } else { clean }
}

// ---------------------------------------------------------------------------------------------
// Writer.

/// Appends scalar summaries to a new TensorBoard event file.
pub struct EventWriter {
    out: BufWriter<File>,
    path: PathBuf,
}

impl EventWriter {
    /// Creates `dir` if needed and a new `events.out.tfevents.<unix_ts>.<hostname>` in it, and
    /// writes the `file_version` record. An existing file is never overwritten: if the name is
    /// taken, `.<pid>.<n>` is appended.
    pub fn create(dir: &Path) -> io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let wall = now_secs();
        let base = format!("{FILE_PREFIX}{}.{}", wall as u64, hostname());
        let mut n = 0u32;
        let (file, path) = loop {
            let name = if n == 0 { base.clone() } else { format!("{base}.{}.{n}", std::process::id()) };
            let path = dir.join(name);
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(f) => break (f, path),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && n < 1000 => n += 1,
                Err(e) => {
                    return Err(io::Error::new(e.kind(), format!("creating event file {}: {e}", path.display())));
                }
            }
        };
        let mut w = Self { out: BufWriter::new(file), path };
        w.out.write_all(&frame(&encode_event(wall, 0, What::FileVersion(FILE_VERSION))))?;
        Ok(w)
    }

    /// Appends one scalar (`summary.value { tag, simple_value }`) stamped with the current time.
    pub fn scalar(&mut self, tag: &str, step: i64, value: f32) -> io::Result<()> {
        self.out.write_all(&frame(&encode_event(now_secs(), step, What::Scalar(tag, value))))
    }

    /// Writes buffered records to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The event file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

// ---------------------------------------------------------------------------------------------
// Reader.

fn bad(path: &Path, offset: usize, what: impl std::fmt::Display) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("{}: record at byte {offset}: {what}", path.display()))
}

struct Pb<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Pb<'a> {
    fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    fn done(&self) -> bool {
        self.pos >= self.buf.len()
    }
    fn varint(&mut self) -> Result<u64, &'static str> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self.buf.get(self.pos).ok_or("truncated varint")?;
            self.pos += 1;
            v |= ((b & 0x7F) as u64) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint longer than 10 bytes")
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], &'static str> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len()).ok_or("truncated field")?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    /// The next (field, wire type, payload): varints come back as their 8 little-endian bytes.
    fn field(&mut self) -> Result<(u32, u8, Field<'a>), &'static str> {
        let key = self.varint()?;
        let (num, wire) = ((key >> 3) as u32, (key & 7) as u8);
        let f = match wire {
            0 => Field::Varint(self.varint()?),
            1 => Field::Fixed64(u64::from_le_bytes(self.take(8)?.try_into().unwrap())),
            2 => {
                let n = self.varint()? as usize;
                Field::Bytes(self.take(n)?)
            }
            5 => Field::Fixed32(u32::from_le_bytes(self.take(4)?.try_into().unwrap())),
            _ => return Err("unsupported protobuf wire type"),
        };
        Ok((num, wire, f))
    }
}

enum Field<'a> {
    Varint(u64),
    Fixed64(u64),
    Fixed32(u32),
    Bytes(&'a [u8]),
}

/// One decoded event (only the fields augur reads).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Event {
    pub wall_time: f64,
    pub step: i64,
    pub file_version: Option<String>,
    /// `(tag, simple_value)` pairs of the summary; values without `simple_value` are skipped.
    pub scalars: Vec<(String, f32)>,
}

fn decode_event(data: &[u8]) -> Result<Event, &'static str> {
    let mut ev = Event::default();
    let mut pb = Pb::new(data);
    while !pb.done() {
        match pb.field()? {
            (1, _, Field::Fixed64(bits)) => ev.wall_time = f64::from_bits(bits),
            (2, _, Field::Varint(v)) => ev.step = v as i64,
            (3, _, Field::Bytes(b)) => ev.file_version = Some(String::from_utf8_lossy(b).into_owned()),
            (5, _, Field::Bytes(summary)) => {
                let mut s = Pb::new(summary);
                while !s.done() {
                    if let (1, _, Field::Bytes(value)) = s.field()? {
                        let mut v = Pb::new(value);
                        let (mut tag, mut simple) = (None, None);
                        while !v.done() {
                            match v.field()? {
                                (1, _, Field::Bytes(t)) => tag = Some(String::from_utf8_lossy(t).into_owned()),
                                (2, _, Field::Fixed32(bits)) => simple = Some(f32::from_bits(bits)),
                                _ => {}
                            }
                        }
                        if let (Some(t), Some(x)) = (tag, simple) {
                            ev.scalars.push((t, x));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(ev)
}

/// Reads every event of one file, checking both CRCs of each record. A truncated last record
/// (a writer stopped mid-write) ends the file; a CRC mismatch or an undecodable record is an
/// `InvalidData` error naming the file and the record's byte offset.
pub fn read_events(path: &Path) -> io::Result<Vec<Event>> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    let mut events = Vec::new();
    let mut pos = 0usize;
    while pos < bytes.len() {
        let rest = &bytes[pos..];
        if rest.len() < 12 {
            break; // truncated header
        }
        let len_bytes = &rest[..8];
        let len_crc = u32::from_le_bytes(rest[8..12].try_into().unwrap());
        if masked_crc32c(len_bytes) != len_crc {
            return Err(bad(path, pos, "length CRC mismatch (not a TFRecord file, or corrupt)"));
        }
        let len = u64::from_le_bytes(len_bytes.try_into().unwrap());
        let Some(total) = usize::try_from(len).ok().and_then(|l| l.checked_add(16)) else {
            return Err(bad(path, pos, format!("record length {len} is too large")));
        };
        if rest.len() < total {
            break; // truncated body
        }
        let data = &rest[12..12 + len as usize];
        let data_crc = u32::from_le_bytes(rest[12 + len as usize..total].try_into().unwrap());
        if masked_crc32c(data) != data_crc {
            return Err(bad(path, pos, "data CRC mismatch"));
        }
        events.push(decode_event(data).map_err(|e| bad(path, pos, format!("bad Event protobuf: {e}")))?);
        pos += total;
    }
    Ok(events)
}

/// All scalars of one event file as `(tag, step, value)`, in file order.
pub fn read_scalars(path: &Path) -> io::Result<Vec<(String, i64, f32)>> {
    Ok(read_events(path)?
        .into_iter()
        .flat_map(|ev| {
            let step = ev.step;
            ev.scalars.into_iter().map(move |(tag, v)| (tag, step, v))
        })
        .collect())
}

/// The `events.out.tfevents.*` files directly in `dir`, sorted by name (i.e. by creation time).
pub fn event_files(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(FILE_PREFIX) && e.path().is_file())
        .map(|e| e.path())
        .collect();
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_vectors() {
        assert_eq!(crc32c(b""), 0);
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
    }

    #[test]
    fn negative_steps_round_trip() {
        let ev = decode_event(&encode_event(1.5, -3, What::Scalar("a", 2.0))).unwrap();
        assert_eq!((ev.step, ev.wall_time, ev.scalars), (-3, 1.5, vec![("a".to_string(), 2.0)]));
    }
}
