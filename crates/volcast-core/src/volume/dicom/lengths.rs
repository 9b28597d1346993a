//! A walk over a DICOM file's element headers, before dicom-object parses it: dicom-object
//! allocates each element's declared length before reading it, so one corrupt length (a flipped
//! byte) would cost gigabytes (measured: 3.8 GB for a 39 KB file). Every defined length must fit
//! in the bytes left; the walk reads only headers and seeks past values.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::Path;

const UNDEFINED: u32 = 0xFFFF_FFFF;
const IMPLICIT_LE: &str = "1.2.840.10008.1.2";
const EXPLICIT_BE: &str = "1.2.840.10008.1.2.2";
const DEFLATED: &str = "1.2.840.10008.1.2.1.99";

/// Explicit VRs whose length is 4 bytes after 2 reserved ones (PS3.5 7.1.2).
fn long_vr(vr: [u8; 2]) -> bool {
    matches!(&vr, b"OB" | b"OD" | b"OF" | b"OL" | b"OV" | b"OW" | b"SQ" | b"UC" | b"UR" | b"UT" | b"UN" | b"SV" | b"UV")
}

/// Refuses a file with an element or item longer than the rest of the file, or an explicit VR
/// that is not two capital letters. Where the walk cannot follow the encoding (a deflated data
/// set, an undefined-length UN) it stops and leaves the file to dicom-object.
pub(super) fn check(path: &Path) -> Result<()> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let size = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut r = BufReader::new(file);
    let mut pos = 132u64;
    r.seek(std::io::SeekFrom::Start(pos)).map_err(|e| Error::io(path, e))?;
    let mut syntax = String::new();
    let (mut explicit, mut big) = (true, false);
    let mut in_meta = true;
    loop {
        let mut tag = [0u8; 4];
        if r.read_exact(&mut tag).is_err() {
            return Ok(());
        }
        pos += 4;
        let le = in_meta || !big;
        let group = if le { u16::from_le_bytes([tag[0], tag[1]]) } else { u16::from_be_bytes([tag[0], tag[1]]) };
        if in_meta && group != 0x0002 {
            // The data set begins: its encoding is the meta group's transfer syntax.
            in_meta = false;
            let ts = syntax.trim_end_matches(['\0', ' ']);
            if ts == DEFLATED {
                return Ok(());
            }
            explicit = ts != IMPLICIT_LE;
            big = ts == EXPLICIT_BE;
            r.seek_relative(-4).map_err(|e| Error::io(path, e))?;
            pos -= 4;
            continue;
        }
        let u32_of = |b: [u8; 4]| if le { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) };
        let mut four = [0u8; 4];
        let (len, vr) = if group == 0xFFFE || !explicit {
            // Items and delimiters, and every element of an implicit data set: 4-byte length.
            if r.read_exact(&mut four).is_err() {
                return Ok(());
            }
            pos += 4;
            (u32_of(four), None)
        } else {
            if r.read_exact(&mut four).is_err() {
                return Ok(());
            }
            pos += 4;
            let vr = [four[0], four[1]];
            if !vr.iter().all(|c| c.is_ascii_uppercase()) {
                // dicom-object would take it as UN with a 4-byte length: refuse it here.
                let elem = if le { u16::from_le_bytes([tag[2], tag[3]]) } else { u16::from_be_bytes([tag[2], tag[3]]) };
                return Err(Error::format(
                    path,
                    format!(
                        "element ({group:04X},{elem:04X}) at byte {} has no valid VR ({vr:02X?}): the file is corrupt",
                        pos - 8
                    ),
                ));
            }
            if long_vr(vr) {
                if r.read_exact(&mut four).is_err() {
                    return Ok(());
                }
                pos += 4;
                (u32_of(four), Some(vr))
            } else {
                let l = if le { u16::from_le_bytes([four[2], four[3]]) } else { u16::from_be_bytes([four[2], four[3]]) };
                (l as u32, Some(vr))
            }
        };
        if len == UNDEFINED {
            if vr == Some(*b"UN") {
                return Ok(());
            }
            // A sequence, item or encapsulated pixel data: walk into it.
            continue;
        }
        let left = size.saturating_sub(pos);
        if len as u64 > left {
            let elem = if le { u16::from_le_bytes([tag[2], tag[3]]) } else { u16::from_be_bytes([tag[2], tag[3]]) };
            return Err(Error::format(
                path,
                format!(
                    "element ({group:04X},{elem:04X}) declares {len} bytes at byte {pos}, but only {left} remain: the file is truncated or corrupt"
                ),
            ));
        }
        if in_meta && tag == [0x02, 0x00, 0x10, 0x00] {
            let mut v = vec![0u8; len as usize];
            if r.read_exact(&mut v).is_err() {
                return Ok(());
            }
            syntax = String::from_utf8_lossy(&v).into_owned();
        } else {
            r.seek_relative(len as i64).map_err(|e| Error::io(path, e))?;
        }
        pos += len as u64;
    }
}
