//! Just enough of the protobuf wire format to read and edit an ONNX file: a message
//! is a list of fields, each kept as its raw bytes, so that everything this code does
//! not touch is written back exactly as it was read.

/// One field's value, by wire type.
#[derive(Debug, Clone, PartialEq)]
pub enum Value<'a> {
    Varint(u64),
    Fixed64([u8; 8]),
    /// Length-delimited: a nested message, a string, bytes or a packed array.
    Bytes(std::borrow::Cow<'a, [u8]>),
    Fixed32([u8; 4]),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Field<'a> {
    pub number: u64,
    pub value: Value<'a>,
}

impl<'a> Field<'a> {
    pub fn bytes(number: u64, payload: Vec<u8>) -> Field<'static> {
        Field {
            number,
            value: Value::Bytes(payload.into()),
        }
    }

    /// The payload of a length-delimited field.
    pub fn payload(&self) -> Option<&[u8]> {
        match &self.value {
            Value::Bytes(b) => Some(b),
            _ => None,
        }
    }
}

pub fn varint(buf: &[u8], pos: &mut usize) -> Option<u64> {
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

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn fixed<const N: usize>(buf: &[u8], pos: &mut usize) -> Option<[u8; N]> {
    let end = pos.checked_add(N)?;
    let bytes: [u8; N] = buf.get(*pos..end)?.try_into().ok()?;
    *pos = end;
    Some(bytes)
}

/// The fields of one message, in file order; `None` when it is malformed.
pub fn parse(buf: &[u8]) -> Option<Vec<Field<'_>>> {
    let mut fields = Vec::new();
    let mut pos = 0;
    while pos < buf.len() {
        let key = varint(buf, &mut pos)?;
        let (number, wire) = (key >> 3, key & 7);
        let value = match wire {
            0 => Value::Varint(varint(buf, &mut pos)?),
            1 => Value::Fixed64(fixed(buf, &mut pos)?),
            2 => {
                let len = usize::try_from(varint(buf, &mut pos)?).ok()?;
                let end = pos.checked_add(len)?;
                let bytes = buf.get(pos..end)?;
                pos = end;
                Value::Bytes(bytes.into())
            }
            5 => Value::Fixed32(fixed(buf, &mut pos)?),
            _ => return None,
        };
        fields.push(Field { number, value });
    }
    Some(fields)
}

/// The wire bytes of a message.
pub fn encode(fields: &[Field]) -> Vec<u8> {
    let mut out = Vec::with_capacity(fields.iter().map(|f| f.payload().map_or(11, |p| p.len() + 6)).sum());
    for f in fields {
        let wire = match f.value {
            Value::Varint(_) => 0,
            Value::Fixed64(_) => 1,
            Value::Bytes(_) => 2,
            Value::Fixed32(_) => 5,
        };
        put_varint(&mut out, (f.number << 3) | wire);
        match &f.value {
            Value::Varint(v) => put_varint(&mut out, *v),
            Value::Fixed64(b) => out.extend_from_slice(b),
            Value::Bytes(b) => {
                put_varint(&mut out, b.len() as u64);
                out.extend_from_slice(b);
            }
            Value::Fixed32(b) => out.extend_from_slice(b),
        }
    }
    out
}

/// The values of a repeated integer field, packed or not (protobuf allows both).
pub fn repeated_varints(fields: &[Field], number: u64) -> Option<Vec<i64>> {
    let mut out = Vec::new();
    for f in fields.iter().filter(|f| f.number == number) {
        match &f.value {
            Value::Varint(v) => out.push(*v as i64),
            Value::Bytes(packed) => {
                let mut pos = 0;
                while pos < packed.len() {
                    out.push(varint(packed, &mut pos)? as i64);
                }
            }
            _ => return None,
        }
    }
    Some(out)
}

/// A packed repeated integer field.
pub fn packed_varints(number: u64, values: &[i64]) -> Field<'static> {
    let mut payload = Vec::new();
    for &v in values {
        put_varint(&mut payload, v as u64);
    }
    Field::bytes(number, payload)
}

/// The first length-delimited field `number` as UTF-8 text.
pub fn string(fields: &[Field], number: u64) -> Option<String> {
    let f = fields.iter().find(|f| f.number == number)?;
    std::str::from_utf8(f.payload()?).ok().map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_then_encode_is_the_identity() {
        let mut msg = vec![0x08, 0x96, 0x01]; // field 1 varint 150
        msg.extend([0x12, 0x03, b'a', b'b', b'c']); // field 2 bytes
        msg.extend([0x19, 1, 2, 3, 4, 5, 6, 7, 8]); // field 3 fixed64
        msg.extend([0x25, 9, 9, 9, 9]); // field 4 fixed32
        let fields = parse(&msg).unwrap();
        assert_eq!(fields.len(), 4);
        assert_eq!(fields[0].value, Value::Varint(150));
        assert_eq!(encode(&fields), msg);
        assert!(parse(&msg[..msg.len() - 1]).is_none());
    }

    #[test]
    fn repeated_integers_read_packed_and_unpacked_and_negative() {
        let packed = packed_varints(1, &[1, 3, 640, -1]);
        let unpacked = [
            Field {
                number: 1,
                value: Value::Varint(1),
            },
            Field {
                number: 1,
                value: Value::Varint(-1i64 as u64),
            },
        ];
        assert_eq!(repeated_varints(&[packed], 1), Some(vec![1, 3, 640, -1]));
        assert_eq!(repeated_varints(&unpacked, 1), Some(vec![1, -1]));
    }

    proptest::proptest! {
        #[test]
        fn fuzz_parse_never_panics(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..64)) {
            // Varints may be written longer than needed, so compare what was read.
            if let Some(fields) = parse(&bytes) {
                let written = encode(&fields);
                proptest::prop_assert_eq!(parse(&written), Some(fields));
            }
        }
    }
}
