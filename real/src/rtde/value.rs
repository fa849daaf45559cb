//! RTDE's field types and values, and their big-endian wire form.

use super::RtdeError;

/// The type of one recipe field, by the name the controller gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FieldType {
    Bool,
    Uint8,
    Int32,
    Uint32,
    Uint64,
    Double,
    Vector3d,
    Vector6d,
    Vector6Int32,
    Vector6Uint32,
}

impl FieldType {
    pub const ALL: [FieldType; 10] = [
        FieldType::Bool,
        FieldType::Uint8,
        FieldType::Int32,
        FieldType::Uint32,
        FieldType::Uint64,
        FieldType::Double,
        FieldType::Vector3d,
        FieldType::Vector6d,
        FieldType::Vector6Int32,
        FieldType::Vector6Uint32,
    ];

    /// The name in a setup reply.
    pub fn name(self) -> &'static str {
        match self {
            FieldType::Bool => "BOOL",
            FieldType::Uint8 => "UINT8",
            FieldType::Int32 => "INT32",
            FieldType::Uint32 => "UINT32",
            FieldType::Uint64 => "UINT64",
            FieldType::Double => "DOUBLE",
            FieldType::Vector3d => "VECTOR3D",
            FieldType::Vector6d => "VECTOR6D",
            FieldType::Vector6Int32 => "VECTOR6INT32",
            FieldType::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    pub fn from_name(name: &str) -> Option<FieldType> {
        FieldType::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Bytes on the wire.
    pub fn size(self) -> usize {
        match self {
            FieldType::Bool | FieldType::Uint8 => 1,
            FieldType::Int32 | FieldType::Uint32 => 4,
            FieldType::Uint64 | FieldType::Double => 8,
            FieldType::Vector3d => 24,
            FieldType::Vector6d => 48,
            FieldType::Vector6Int32 | FieldType::Vector6Uint32 => 24,
        }
    }
}

/// One field's value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Int32(i32),
    Uint32(u32),
    Uint64(u64),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

impl Value {
    pub fn field_type(&self) -> FieldType {
        match self {
            Value::Bool(_) => FieldType::Bool,
            Value::Uint8(_) => FieldType::Uint8,
            Value::Int32(_) => FieldType::Int32,
            Value::Uint32(_) => FieldType::Uint32,
            Value::Uint64(_) => FieldType::Uint64,
            Value::Double(_) => FieldType::Double,
            Value::Vector3d(_) => FieldType::Vector3d,
            Value::Vector6d(_) => FieldType::Vector6d,
            Value::Vector6Int32(_) => FieldType::Vector6Int32,
            Value::Vector6Uint32(_) => FieldType::Vector6Uint32,
        }
    }

    pub fn write(&self, out: &mut Vec<u8>) {
        match self {
            Value::Bool(b) => out.push(u8::from(*b)),
            Value::Uint8(v) => out.push(*v),
            Value::Int32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Uint32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Uint64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Vector3d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Int32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Uint32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// A value of type `t` from the front of `bytes`; `field` names it in errors.
    pub fn read(t: FieldType, bytes: &[u8], field: &str) -> Result<Value, RtdeError> {
        let need = t.size();
        if bytes.len() < need {
            return Err(RtdeError::Malformed(format!(
                "field {field} ({}) needs {need} bytes, {} left",
                t.name(),
                bytes.len()
            )));
        }
        let b4 = |k: usize| -> [u8; 4] { bytes[4 * k..4 * k + 4].try_into().expect("4 bytes") };
        let b8 = |k: usize| -> [u8; 8] { bytes[8 * k..8 * k + 8].try_into().expect("8 bytes") };
        Ok(match t {
            FieldType::Bool => match bytes[0] {
                0 => Value::Bool(false),
                1 => Value::Bool(true),
                other => {
                    return Err(RtdeError::Malformed(format!(
                        "field {field} (BOOL) is {other}, neither 0 nor 1"
                    )));
                }
            },
            FieldType::Uint8 => Value::Uint8(bytes[0]),
            FieldType::Int32 => Value::Int32(i32::from_be_bytes(b4(0))),
            FieldType::Uint32 => Value::Uint32(u32::from_be_bytes(b4(0))),
            FieldType::Uint64 => Value::Uint64(u64::from_be_bytes(b8(0))),
            FieldType::Double => Value::Double(f64::from_be_bytes(b8(0))),
            FieldType::Vector3d => {
                Value::Vector3d(std::array::from_fn(|k| f64::from_be_bytes(b8(k))))
            }
            FieldType::Vector6d => {
                Value::Vector6d(std::array::from_fn(|k| f64::from_be_bytes(b8(k))))
            }
            FieldType::Vector6Int32 => {
                Value::Vector6Int32(std::array::from_fn(|k| i32::from_be_bytes(b4(k))))
            }
            FieldType::Vector6Uint32 => {
                Value::Vector6Uint32(std::array::from_fn(|k| u32::from_be_bytes(b4(k))))
            }
        })
    }
}
