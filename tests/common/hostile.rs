//! Builders of hostile inputs (NRRD headers, gzip members and bombs, voxel bytes) and a guard
//! that runs a load with a time limit and catches its panic, for tests/hostile_values.rs and
//! tests/proptest_parsers.rs.
#![allow(dead_code)]

use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc;
use std::time::Duration;
use volcast::volume::{Endian, ScalarType};

/// One gzip member of `bytes`.
pub fn gz(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// `bytes` as two gzip members split at `at`, as `cat a.gz b.gz` makes (RFC 1952 allows it).
pub fn gz_two_members(bytes: &[u8], at: usize) -> Vec<u8> {
    let mut out = gz(&bytes[..at]);
    out.extend(gz(&bytes[at..]));
    out
}

/// A small gzip that inflates to `inflated` zero bytes (one member).
pub fn gzip_bomb(inflated: usize) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    let chunk = vec![0u8; 1 << 20];
    let mut left = inflated;
    while left > 0 {
        let n = left.min(chunk.len());
        e.write_all(&chunk[..n]).unwrap();
        left -= n;
    }
    e.finish().unwrap()
}

/// `members` gzip members of 1 MiB of zeros each: a multi-member bomb.
pub fn gzip_member_bomb(members: usize) -> Vec<u8> {
    let one = gz(&vec![0u8; 1 << 20]);
    one.repeat(members)
}

/// An attached NRRD file: magic, `fields` (one per line, no trailing newline needed), blank line,
/// payload.
pub fn nrrd_attached(fields: &str, payload: &[u8]) -> Vec<u8> {
    let mut out = format!("NRRD0004\n{}\n\n", fields.trim_end()).into_bytes();
    out.extend_from_slice(payload);
    out
}

/// A detached NRRD header naming `data_file`.
pub fn nrrd_detached(fields: &str, data_file: &str) -> Vec<u8> {
    format!("NRRD0004\n{}\ndata file: {data_file}\n", fields.trim_end()).into_bytes()
}

/// The NRRD spelling of a type.
pub fn nrrd_type(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::U8 => "uchar",
        ScalarType::I8 => "signed char",
        ScalarType::U16 => "ushort",
        ScalarType::I16 => "short",
        ScalarType::U32 => "uint",
        ScalarType::I32 => "int",
        ScalarType::F32 => "float",
        ScalarType::F64 => "double",
    }
}

/// Little- or big-endian bytes of `values` stored as `ty` (f32 or f64; others by `as`).
pub fn bytes_of(ty: ScalarType, endian: Endian, values: &[f64]) -> Vec<u8> {
    let mut out = Vec::new();
    for &v in values {
        macro_rules! put {
            ($t:ty) => {{
                let x = v as $t;
                out.extend(match endian {
                    Endian::Little => x.to_le_bytes().to_vec(),
                    Endian::Big => x.to_be_bytes().to_vec(),
                })
            }};
        }
        match ty {
            ScalarType::U8 => put!(u8),
            ScalarType::I8 => put!(i8),
            ScalarType::U16 => put!(u16),
            ScalarType::I16 => put!(i16),
            ScalarType::U32 => put!(u32),
            ScalarType::I32 => put!(i32),
            ScalarType::F32 => put!(f32),
            ScalarType::F64 => put!(f64),
        }
    }
    out
}

/// How a guarded call ended.
#[derive(Debug)]
pub enum Outcome<T> {
    Returned(T),
    Panicked(String),
    /// Still running after the limit (left running on its thread).
    Hung,
}

/// Runs `f` on its own thread, catching a panic, and gives up after `limit`.
pub fn guarded<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> Outcome<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = catch_unwind(AssertUnwindSafe(f));
        let _ = tx.send(r);
    });
    match rx.recv_timeout(limit) {
        Ok(Ok(v)) => Outcome::Returned(v),
        Ok(Err(p)) => Outcome::Panicked(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "non-string panic".into()),
        ),
        Err(_) => Outcome::Hung,
    }
}

/// The first number after `prefix` in `msg` ("found at least 1048641 bytes" -> 1048641).
pub fn number_after(msg: &str, prefix: &str) -> Option<u64> {
    let rest = &msg[msg.find(prefix)? + prefix.len()..];
    let digits: String = rest.trim_start().chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().ok()
}
