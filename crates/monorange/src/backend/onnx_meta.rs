//! Reads an ONNX file's custom metadata (`metadata_props`) straight from the protobuf,
//! for runtimes whose API does not expose it (OpenVINO's C API).

use std::collections::HashMap;

use super::onnx_fields::{ENTRY_KEY, ENTRY_VALUE, MODEL_METADATA};
use super::proto;

/// The model's custom metadata, such as Ultralytics' `names` and `imgsz`.
pub fn read_metadata(model_bytes: &[u8]) -> HashMap<String, String> {
    let mut out = HashMap::new();
    let fields = proto::parse(model_bytes).unwrap_or_default();
    for entry in fields.iter().filter(|f| f.number == MODEL_METADATA) {
        let Some(entry) = entry.payload().and_then(proto::parse) else {
            continue;
        };
        if let (Some(k), Some(v)) = (proto::string(&entry, ENTRY_KEY), proto::string(&entry, ENTRY_VALUE)) {
            out.insert(k, v);
        }
    }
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
