//! TensorBoard event files: CRC-32C, the record encoding byte for byte, round trips, and the
//! reader's handling of corrupt and truncated files.

use augur::runs::tfevents::{
    EventWriter, FILE_PREFIX, FILE_VERSION, crc32c, event_files, masked_crc32c, read_events, read_scalars,
};
use std::path::Path;

#[test]
fn crc32c_known_vectors() {
    assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    assert_eq!(crc32c(b""), 0);
    assert_eq!(crc32c(b"a"), 0xC1D0_4330);
    // RFC 3720 (iSCSI) B.4: 32 bytes of zeros, of 0xff, ascending and descending.
    assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
    assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
    let up: Vec<u8> = (0..32).collect();
    let down: Vec<u8> = (0..32).rev().collect();
    assert_eq!(crc32c(&up), 0x46DD_794E);
    assert_eq!(crc32c(&down), 0x113F_DB5C);
    // Masking: rotate right by 15, add 0xa282ead8.
    assert_eq!(masked_crc32c(b""), 0xA282_EAD8);
    assert_eq!(masked_crc32c(b"123456789"), 0xE306_9283u32.rotate_right(15).wrapping_add(0xA282_EAD8));
}

/// The TFRecord frames of a file, checked by hand (independently of the reader).
fn frames(path: &Path) -> Vec<Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let len = u64::from_le_bytes(bytes[pos..pos + 8].try_into().unwrap()) as usize;
        assert_eq!(
            u32::from_le_bytes(bytes[pos + 8..pos + 12].try_into().unwrap()),
            masked_crc32c(&bytes[pos..pos + 8])
        );
        let data = bytes[pos + 12..pos + 12 + len].to_vec();
        assert_eq!(u32::from_le_bytes(bytes[pos + 12 + len..pos + 16 + len].try_into().unwrap()), masked_crc32c(&data));
        out.push(data);
        pos += 16 + len;
    }
    assert_eq!(pos, bytes.len());
    out
}

#[test]
fn records_are_the_event_protobuf_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = EventWriter::create(dir.path()).unwrap();
    w.scalar("a", 5, 1.0).unwrap();
    w.flush().unwrap();
    let f = frames(w.path());
    assert_eq!(f.len(), 2);
    // Record 0: wall_time (field 1, fixed64) then file_version (field 3, length-delimited).
    assert_eq!(f[0][0], 0x09);
    let wall = f64::from_le_bytes(f[0][1..9].try_into().unwrap());
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
    assert!((now - wall).abs() < 60.0, "wall_time {wall} vs now {now}");
    let mut v = vec![0x1A, FILE_VERSION.len() as u8];
    v.extend_from_slice(FILE_VERSION.as_bytes());
    assert_eq!(&f[0][9..], &v[..]);
    // Record 1: wall_time, step = 5 (field 2, varint), summary (field 5) { value (1) { tag (1) "a", simple_value (2, fixed32) 1.0 } }.
    assert_eq!(f[1][0], 0x09);
    assert_eq!(&f[1][9..], &[0x10, 0x05, 0x2A, 0x0A, 0x0A, 0x08, 0x0A, 0x01, b'a', 0x15, 0x00, 0x00, 0x80, 0x3F]);
}

#[test]
fn scalars_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = EventWriter::create(&dir.path().join("new/sub")).unwrap();
    let name = w.path().file_name().unwrap().to_string_lossy().into_owned();
    let rest = name.strip_prefix(FILE_PREFIX).expect("events.out.tfevents. prefix");
    let (ts, host) = rest.split_once('.').unwrap();
    assert!(ts.len() >= 10 && ts.chars().all(|c| c.is_ascii_digit()), "{name}");
    assert!(!host.is_empty(), "{name}");
    let written: Vec<(String, i64, f32)> = vec![
        ("policy/loss".into(), 1, 0.75),
        ("policy/loss".into(), 2, 0.5),
        ("eval/score".into(), 1 << 40, 87.5),
        ("naïve tag, with comma".into(), -7, -1e-30),
        ("big".into(), i64::MAX, f32::MAX),
    ];
    for (t, s, v) in &written {
        w.scalar(t, *s, *v).unwrap();
    }
    w.scalar("nan", 3, f32::NAN).unwrap();
    w.flush().unwrap();
    let back = read_scalars(w.path()).unwrap();
    assert_eq!(&back[..5], &written[..]);
    assert_eq!(back[5].0, "nan");
    assert!(back[5].2.is_nan());
    let events = read_events(w.path()).unwrap();
    assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
    assert!(events[0].scalars.is_empty());
    assert_eq!(events.len(), 7);
}

#[test]
fn two_writers_in_one_second_do_not_clobber() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = EventWriter::create(dir.path()).unwrap();
    let mut b = EventWriter::create(dir.path()).unwrap();
    assert_ne!(a.path(), b.path());
    a.scalar("x", 1, 1.0).unwrap();
    b.scalar("x", 1, 2.0).unwrap();
    a.flush().unwrap();
    b.flush().unwrap();
    let files = event_files(dir.path()).unwrap();
    assert_eq!(files.len(), 2);
    let mut vals: Vec<f32> = files.iter().flat_map(|f| read_scalars(f).unwrap()).map(|s| s.2).collect();
    vals.sort_by(f32::total_cmp);
    assert_eq!(vals, vec![1.0, 2.0]);
}

#[test]
fn corrupt_data_is_an_error_and_a_truncated_tail_is_tolerated() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = EventWriter::create(dir.path()).unwrap();
    for s in 0..3 {
        w.scalar("loss", s, s as f32).unwrap();
    }
    w.flush().unwrap();
    let path = w.path().to_path_buf();
    drop(w);
    let bytes = std::fs::read(&path).unwrap();

    let cut = dir.path().join("cut");
    std::fs::write(&cut, &bytes[..bytes.len() - 3]).unwrap();
    assert_eq!(read_scalars(&cut).unwrap(), vec![("loss".into(), 0, 0.0), ("loss".into(), 1, 1.0)]);

    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 6] ^= 0x40; // inside the last record's data
    let badp = dir.path().join("bad");
    std::fs::write(&badp, &bad).unwrap();
    let e = read_scalars(&badp).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
    let msg = e.to_string();
    assert!(msg.contains("CRC") && msg.contains("bad") && msg.contains("record at byte"), "{msg}");

    let junk = dir.path().join("junk");
    std::fs::write(&junk, b"step,wall_time,tag,value\n1,2,a,3\n").unwrap();
    assert!(read_scalars(&junk).unwrap_err().to_string().contains("length CRC"));
}
