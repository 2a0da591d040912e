//! Protobuf messages built from a field table: the recording's samples, commands and running
//! figures are protobuf (Foxglove and PlotJuggler decode it from the schema each channel
//! carries), because JSON cannot hold NaN, which a sensor fault or a dropout produces.
//!
//! Field `k` of a table is protobuf field number `k + 1`. Every field is written, zero or
//! not, so that a decoder never has to tell "0" from "absent". Encoding reuses one buffer.

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

/// A field's protobuf type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Double,
    Int64,
    UInt64,
    Text,
}

impl Kind {
    fn proto(self) -> Type {
        match self {
            Self::Double => Type::Double,
            Self::Int64 => Type::Int64,
            Self::UInt64 => Type::Uint64,
            Self::Text => Type::String,
        }
    }
}

/// The schema of message `package.message` with `fields` (name, kind), as the serialized
/// `FileDescriptorSet` Foxglove's "protobuf" schema encoding expects.
pub fn schema(package: &str, message: &str, fields: &[(String, Kind)]) -> Vec<u8> {
    let field = fields
        .iter()
        .zip(1..)
        .map(|((name, kind), number)| FieldDescriptorProto {
            name: Some(name.clone()),
            number: Some(number),
            label: Some(Label::Optional as i32),
            r#type: Some(kind.proto() as i32),
            json_name: Some(name.clone()),
            ..Default::default()
        })
        .collect();
    let file = FileDescriptorProto {
        name: Some(format!("{package}/{message}.proto")),
        package: Some(package.into()),
        message_type: vec![DescriptorProto {
            name: Some(message.into()),
            field,
            ..Default::default()
        }],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

/// One message being written: `field` after `field`, in table order.
#[derive(Default)]
pub struct Writer {
    buf: Vec<u8>,
    next: u32,
}

impl Writer {
    /// Starts the next message (the buffer keeps its capacity).
    pub fn begin(&mut self) -> &mut Self {
        self.buf.clear();
        self.next = 1;
        self
    }

    fn key(&mut self, wire_type: u64) {
        varint(&mut self.buf, u64::from(self.next) << 3 | wire_type);
        self.next += 1;
    }

    pub fn double(&mut self, v: f64) -> &mut Self {
        self.key(1);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// An int64 (two's complement varint, as protobuf's int64).
    pub fn int(&mut self, v: i64) -> &mut Self {
        self.key(0);
        varint(&mut self.buf, v as u64);
        self
    }

    pub fn uint(&mut self, v: u64) -> &mut Self {
        self.key(0);
        varint(&mut self.buf, v);
        self
    }

    pub fn text(&mut self, s: &str) -> &mut Self {
        self.key(2);
        varint(&mut self.buf, s.len() as u64);
        self.buf.extend_from_slice(s.as_bytes());
        self
    }

    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }
}

fn varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// A decoded field value (for readers and tests): the wire gives no more than this without
/// the schema; `Varint` is an int64 or uint64 as the schema says.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded {
    Varint(u64),
    Double(f64),
    Text(String),
}

impl Decoded {
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Self::Double(v) => Some(*v),
            Self::Varint(v) => Some(*v as i64 as f64),
            Self::Text(_) => None,
        }
    }
}

/// The fields of one message, by field number, in wire order.
pub fn decode(mut data: &[u8]) -> Result<Vec<(u32, Decoded)>, String> {
    fn read_varint(data: &mut &[u8]) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let (&b, rest) = data.split_first().ok_or("truncated varint")?;
            *data = rest;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err("varint longer than 10 bytes".into())
    }
    let mut out = Vec::new();
    while !data.is_empty() {
        let key = read_varint(&mut data)?;
        let number = (key >> 3) as u32;
        let value = match key & 7 {
            0 => Decoded::Varint(read_varint(&mut data)?),
            1 => {
                let (b, rest) = data.split_first_chunk::<8>().ok_or("truncated double")?;
                data = rest;
                Decoded::Double(f64::from_le_bytes(*b))
            }
            2 => {
                let n = read_varint(&mut data)? as usize;
                if n > data.len() {
                    return Err("truncated string".into());
                }
                let (s, rest) = data.split_at(n);
                data = rest;
                Decoded::Text(String::from_utf8_lossy(s).into_owned())
            }
            w => return Err(format!("wire type {w} is not one this schema uses")),
        };
        out.push((number, value));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_reads_back_field_for_field_nan_and_negatives_included() {
        let mut w = Writer::default();
        w.begin().uint(7).double(f64::NAN).int(-1).text("pdc,v2").double(-0.0);
        let d = decode(w.bytes()).unwrap();
        assert_eq!(d.len(), 5);
        assert_eq!(d[0], (1, Decoded::Varint(7)));
        assert!(matches!(d[1], (2, Decoded::Double(v)) if v.is_nan()));
        assert_eq!(d[2].1.as_f64(), Some(-1.0));
        assert_eq!(d[3], (4, Decoded::Text("pdc,v2".into())));
        assert!(matches!(d[4], (5, Decoded::Double(v)) if v == 0.0 && v.is_sign_negative()));
        // The buffer is reused: a second message starts from field 1 again.
        w.begin().uint(300);
        assert_eq!(decode(w.bytes()).unwrap(), vec![(1, Decoded::Varint(300))]);
    }

    #[test]
    fn the_schema_names_each_field_with_its_number_and_type() {
        let fields = [("seq".to_string(), Kind::UInt64), ("T_sen".to_string(), Kind::Double)];
        let set = FileDescriptorSet::decode(schema("eps_hil", "PlantSample", &fields).as_slice())
            .unwrap();
        let m = &set.file[0].message_type[0];
        assert_eq!(set.file[0].package.as_deref(), Some("eps_hil"));
        assert_eq!(m.name.as_deref(), Some("PlantSample"));
        let f: Vec<(&str, i32, i32)> = m
            .field
            .iter()
            .map(|f| (f.name.as_deref().unwrap(), f.number.unwrap(), f.r#type.unwrap()))
            .collect();
        assert_eq!(f, [("seq", 1, Type::Uint64 as i32), ("T_sen", 2, Type::Double as i32)]);
    }

    #[test]
    fn a_truncated_message_is_an_error_not_a_panic() {
        let mut w = Writer::default();
        w.begin().double(1.0).text("abc");
        let b = w.bytes();
        for cut in 1..b.len() {
            // Byte 9 ends the double: what precedes it is a whole message.
            assert!(decode(&b[..cut]).is_err() || cut == 9, "cut at {cut}");
        }
    }
}
