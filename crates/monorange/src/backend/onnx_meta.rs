//! Reads an ONNX file's custom metadata (`metadata_props`) straight from the protobuf,
//! for runtimes whose API does not expose it (OpenVINO's C API). Only the few wire
//! types that ModelProto uses are walked; everything else is skipped by length.

use std::collections::HashMap;

/// `ModelProto.metadata_props` is field 14; each entry has key = 1 and value = 2.
const METADATA_PROPS_FIELD: u64 = 14;

fn varint(buf: &[u8], pos: &mut usize) -> Option<u64> {
    let mut value = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *buf.get(*pos)?;
        *pos += 1;
        value |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Some(value);
        }
    }
    None
}

/// Walks one message's fields, calling `on_bytes(field, payload)` for each
/// length-delimited field. `None` on a malformed message.
fn for_each_bytes_field<'a>(buf: &'a [u8], mut on_bytes: impl FnMut(u64, &'a [u8])) -> Option<()> {
    let mut pos = 0;
    while pos < buf.len() {
        let key = varint(buf, &mut pos)?;
        let (field, wire) = (key >> 3, key & 7);
        match wire {
            0 => {
                varint(buf, &mut pos)?;
            }
            1 => pos += 8,
            2 => {
                let len = usize::try_from(varint(buf, &mut pos)?).ok()?;
                let end = pos.checked_add(len)?;
                on_bytes(field, buf.get(pos..end)?);
                pos = end;
            }
            5 => pos += 4,
            _ => return None,
        }
    }
    (pos == buf.len()).then_some(())
}

/// The model's custom metadata, such as Ultralytics' `names` and `imgsz`.
pub fn read_metadata(model_bytes: &[u8]) -> HashMap<String, String> {
    let mut out = HashMap::new();
    let _ = for_each_bytes_field(model_bytes, |field, entry| {
        if field != METADATA_PROPS_FIELD {
            return;
        }
        let (mut key, mut value) = (None, None);
        let _ = for_each_bytes_field(entry, |f, bytes| match f {
            1 => key = std::str::from_utf8(bytes).ok(),
            2 => value = std::str::from_utf8(bytes).ok(),
            _ => {}
        });
        if let (Some(k), Some(v)) = (key, value) {
            out.insert(k.to_string(), v.to_string());
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small ModelProto: an IR version, a producer, and two metadata entries.
    fn model_bytes() -> Vec<u8> {
        let entry = |k: &[u8], v: &[u8]| [bytes_field(1, k), bytes_field(2, v)].concat();
        let mut m = vec![0x08, 0x08];
        m.extend(bytes_field(2, b"pytorch"));
        m.extend(bytes_field(
            14,
            &entry(b"names", b"{0: 'person', 1: 'bicycle', 2: 'car'}"),
        ));
        m.extend(bytes_field(14, &entry(b"imgsz", b"[640, 640]")));
        m
    }

    proptest::proptest! {
        #[test]
        fn fuzz_onnx_metadata_never_panics(bytes in crate::fuzz::bytes_like(&[&model_bytes()])) {
            let meta = read_metadata(&bytes);
            proptest::prop_assert!(meta.len() <= bytes.len());
        }
    }

    fn bytes_field(field: u64, payload: &[u8]) -> Vec<u8> {
        let mut v = vec![((field << 3) | 2) as u8, payload.len() as u8];
        v.extend_from_slice(payload);
        v
    }

    #[test]
    fn finds_metadata_between_other_fields() {
        let mut entry = bytes_field(1, b"imgsz");
        entry.extend(bytes_field(2, b"[640, 640]"));
        let mut model = vec![0x08, 0x07]; // ir_version = 7 (varint field 1)
        model.extend(bytes_field(7, b"graph bytes")); // graph
        model.extend(bytes_field(14, &entry));
        let meta = read_metadata(&model);
        assert_eq!(meta.get("imgsz").map(String::as_str), Some("[640, 640]"));
        assert!(read_metadata(b"\xff\xff\xff").is_empty());
        assert!(read_metadata(&model[..model.len() - 3]).len() <= 1);
    }
}
