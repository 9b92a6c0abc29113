//! Inputs for the parsers' fuzz tests (the `fuzz_` tests beside each parser): random
//! bytes, and valid examples with a few random edits, which reach far deeper into a
//! parser than noise does. CI runs proptest's default 256 cases of each;
//! `scripts/fuzz` runs 10,000.

use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Edit {
    Flip(usize, u8),
    Insert(usize, u8),
    Delete(usize, usize),
    Truncate(usize),
    Repeat(usize, usize),
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        let n = bytes.len().max(1);
        match *e {
            Edit::Flip(i, b) => {
                if let Some(x) = bytes.get_mut(i % n) {
                    *x ^= b;
                }
            }
            Edit::Insert(i, b) => bytes.insert((i % n).min(bytes.len()), b),
            Edit::Delete(i, len) => {
                let start = (i % n).min(bytes.len());
                let end = (start + len % 16).min(bytes.len());
                bytes.drain(start..end);
            }
            Edit::Truncate(i) => bytes.truncate(i % n),
            Edit::Repeat(i, len) => {
                let start = (i % n).min(bytes.len());
                let end = (start + len % 32).min(bytes.len());
                let chunk = bytes[start..end].to_vec();
                bytes.splice(start..start, chunk);
            }
        }
    }
    bytes
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<usize>(), any::<usize>()).prop_map(|(i, l)| Edit::Delete(i, l)),
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), any::<usize>()).prop_map(|(i, l)| Edit::Repeat(i, l)),
    ]
}

/// Random bytes, or one of the valid `seeds` with up to eight edits.
pub fn bytes_like(seeds: &[&[u8]]) -> impl Strategy<Value = Vec<u8>> {
    let seeds: Vec<Vec<u8>> = seeds.iter().map(|s| s.to_vec()).collect();
    let n = seeds.len().max(1);
    prop_oneof![
        1 => proptest::collection::vec(any::<u8>(), 0..512),
        4 => (0..n, proptest::collection::vec(edit(), 0..8))
            .prop_map(move |(k, edits)| apply(seeds.get(k).cloned().unwrap_or_default(), &edits)),
    ]
}

/// The same as text (invalid UTF-8 replaced), for parsers of text.
pub fn text_like(seeds: &[&str]) -> impl Strategy<Value = String> {
    let seeds: Vec<&[u8]> = seeds.iter().map(|s| s.as_bytes()).collect();
    bytes_like(&seeds).prop_map(|b| String::from_utf8_lossy(&b).into_owned())
}
