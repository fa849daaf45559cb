//! Reads a tensor saved with `torch.save(tensor, path)`, without Python: the AuRL dataset keeps
//! each sample's action in such a file (`params.pt`); and a state dict, `torch.save(model.
//! state_dict(), path)`, the form torchvision's and most published weights come in.
//!
//! Written by hand because the one well-kept Rust reader of PyTorch files, `pytorch-reader`
//! (burn's), accepts only files whose root is a dictionary of tensors (a state dict) and
//! refuses a bare tensor; one reader, with one set of bounds per kind of file, then serves
//! both. This reader knows both containers `torch.save` has written since
//! 2017: the ZIP archive of PyTorch 1.6 and later (`<name>/data.pkl` plus one raw blob per
//! storage under `<name>/data/<key>`, opened with the `zip` crate), and the legacy stream of
//! 0.4 to 1.5 (five pickles, then each storage as a little-endian element count and its bytes).
//!
//! The pickle is interpreted, never executed: it may build tuples, lists, dictionaries,
//! numbers and strings, and call exactly two things, `torch._utils._rebuild_tensor_v2` (and
//! its older form) and `collections.OrderedDict`. Any other callable is an error naming it, so
//! a hostile file cannot run code, and every length it declares is checked against the bytes
//! it holds. Nor can a file of a few hundred bytes exhaust the reader: the values the pickle
//! builds are bounded in number and nesting (memo references that copy themselves, millions of
//! nested lists), a tensor's elements must lie inside its storage (no shape of 10^10 over a
//! stride of 0, no offset that wraps), and all index arithmetic is checked.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A `torch.save` file this reader refuses, with the reason.
#[derive(Debug, Error)]
#[error("{path}: {reason}")]
pub struct TorchFileError {
    pub path: PathBuf,
    pub reason: String,
}

/// Element type of a storage, from the storage class the pickle names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DType {
    Float64,
    Float32,
    Float16,
    BFloat16,
    Int64,
    Int32,
    Int16,
    Int8,
    UInt8,
    Bool,
}

impl DType {
    fn from_storage_class(name: &str) -> Option<DType> {
        Some(match name {
            "DoubleStorage" => DType::Float64,
            "FloatStorage" => DType::Float32,
            "HalfStorage" => DType::Float16,
            "BFloat16Storage" => DType::BFloat16,
            "LongStorage" => DType::Int64,
            "IntStorage" => DType::Int32,
            "ShortStorage" => DType::Int16,
            "CharStorage" => DType::Int8,
            "ByteStorage" => DType::UInt8,
            "BoolStorage" => DType::Bool,
            _ => return None,
        })
    }

    pub fn size(self) -> usize {
        match self {
            DType::Float64 | DType::Int64 => 8,
            DType::Float32 | DType::Int32 => 4,
            DType::Float16 | DType::BFloat16 | DType::Int16 => 2,
            DType::Int8 | DType::UInt8 | DType::Bool => 1,
        }
    }

    /// Element `b` (exactly `size()` bytes) as f64, which holds every value of these types
    /// exactly but for 64-bit integers beyond 2^53 (`None`).
    fn decode(self, b: &[u8], little_endian: bool) -> Option<f64> {
        macro_rules! num {
            ($t:ty) => {{
                let a = b.try_into().expect("element size checked");
                if little_endian {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }
            }};
        }
        Some(match self {
            DType::Float64 => num!(f64),
            DType::Float32 => f64::from(num!(f32)),
            DType::Float16 => f64::from(half::f16::from_bits(num!(u16))),
            DType::BFloat16 => f64::from(half::bf16::from_bits(num!(u16))),
            DType::Int64 => {
                let v = num!(i64);
                if v.unsigned_abs() > 1 << 53 {
                    return None;
                }
                v as f64
            }
            DType::Int32 => f64::from(num!(i32)),
            DType::Int16 => f64::from(num!(i16)),
            DType::Int8 => f64::from(b[0] as i8),
            DType::UInt8 => f64::from(b[0]),
            DType::Bool => f64::from(u8::from(b[0] != 0)),
        })
    }
}

/// A tensor read from a file: its element type, shape and values in row-major order.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub dtype: DType,
    pub shape: Vec<usize>,
    pub values: Vec<f64>,
}

/// What one kind of file may hold, so that no declared length is taken on trust.
#[derive(Clone, Copy, Debug)]
struct Limits {
    /// The file, and each entry of its archive once inflated.
    file_bytes: u64,
    /// A tensor's elements.
    elements: usize,
    /// Values the pickle may build or copy, with every 64 bytes of a string counted as one.
    values: usize,
}

/// A saved action: a few hundred bytes; its pickle builds some thirty values.
const TENSOR_FILE: Limits = Limits {
    file_bytes: 4 << 20,
    elements: 1 << 20,
    values: 100_000,
};

/// A network's state dict: torchvision's ResNet-18 is 47 MB in 122 tensors, the largest of
/// 2.4 million elements; a base-sized transformer is some 400 MB in a few hundred.
const STATE_DICT: Limits = Limits {
    file_bytes: 4 << 30,
    elements: 1 << 28,
    values: 2_000_000,
};

/// Deepest nesting of tuples, lists and dictionaries (a saved tensor's: 3), and most open
/// MARKs.
const MAX_DEPTH: usize = 32;
/// Most dimensions of a tensor.
const MAX_RANK: usize = 16;

/// Reads the tensor `torch.save` wrote to `path`.
pub fn read_tensor(path: &Path) -> Result<Tensor, TorchFileError> {
    read_bounded(path, TENSOR_FILE).and_then(|bytes| {
        parse(&bytes).map_err(|reason| TorchFileError {
            path: path.to_path_buf(),
            reason,
        })
    })
}

/// Reads the state dict (`torch.save(model.state_dict(), path)`) at `path`: each tensor by
/// name, in the file's order.
pub fn read_state_dict(path: &Path) -> Result<Vec<(String, Tensor)>, TorchFileError> {
    read_bounded(path, STATE_DICT).and_then(|bytes| {
        parse_state_dict(&bytes).map_err(|reason| TorchFileError {
            path: path.to_path_buf(),
            reason,
        })
    })
}

/// The bytes of `path`, if it is within `limits`.
fn read_bounded(path: &Path, limits: Limits) -> Result<Vec<u8>, TorchFileError> {
    let fail = |reason: String| TorchFileError {
        path: path.to_path_buf(),
        reason,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| fail(e.to_string()))?
        .len();
    if size > limits.file_bytes {
        return Err(fail(format!(
            "{size} bytes; a saved file of this kind is far smaller"
        )));
    }
    std::fs::read(path).map_err(|e| fail(e.to_string()))
}

/// Parses the bytes of a `torch.save` file holding one tensor.
pub fn parse(bytes: &[u8]) -> Result<Tensor, String> {
    let opened = open(bytes, TENSOR_FILE)?;
    let tensor = opened.root.into_tensor()?;
    let data = &opened.storages[&tensor.storage.key];
    tensor.materialize(data, opened.little_endian, TENSOR_FILE.elements)
}

/// Parses the bytes of a `torch.save` file holding a dictionary of tensors by name.
pub fn parse_state_dict(bytes: &[u8]) -> Result<Vec<(String, Tensor)>, String> {
    let opened = open(bytes, STATE_DICT)?;
    let Value::Dict(items) = opened.root else {
        return Err(format!(
            "holds {}, not a state dict (a dictionary of tensors)",
            opened.root.describe()
        ));
    };
    items
        .into_iter()
        .map(|(key, value)| {
            let Value::Str(name) = key else {
                return Err(format!("a state dict keyed by {}", key.describe()));
            };
            let Value::Tensor(tensor) = value else {
                return Err(format!("{name}: holds {}, not a tensor", value.describe()));
            };
            let data = &opened.storages[&tensor.storage.key];
            let tensor = tensor
                .materialize(data, opened.little_endian, STATE_DICT.elements)
                .map_err(|e| format!("{name}: {e}"))?;
            Ok((name, tensor))
        })
        .collect()
}

/// A file's root value and the bytes of every storage it refers to, by key.
struct Opened {
    root: Value,
    storages: HashMap<String, Vec<u8>>,
    little_endian: bool,
}

impl Value {
    /// The storage keys of the tensors a file's root holds: itself, or a dictionary's values.
    fn storage_keys(&self) -> Vec<&str> {
        self.tensor_refs().map(|t| t.storage.key.as_str()).collect()
    }

    /// The tensors a file's root holds: itself, or a dictionary's values.
    fn tensor_refs(&self) -> Box<dyn Iterator<Item = &TensorRef> + '_> {
        match self {
            Value::Tensor(t) => Box::new(std::iter::once(t)),
            Value::Dict(items) => Box::new(items.iter().filter_map(|(_, v)| match v {
                Value::Tensor(t) => Some(t),
                _ => None,
            })),
            _ => Box::new(std::iter::empty()),
        }
    }
}

fn open(bytes: &[u8], limits: Limits) -> Result<Opened, String> {
    if bytes.starts_with(b"PK\x03\x04") {
        open_zip(bytes, limits)
    } else if bytes.starts_with(b"\x80") {
        open_legacy(bytes, limits)
    } else if bytes.is_empty() {
        Err("empty file".into())
    } else {
        Err("not a torch.save file (neither a ZIP archive nor a pickle stream)".into())
    }
}

fn open_zip(bytes: &[u8], limits: Limits) -> Result<Opened, String> {
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| format!("not a readable ZIP archive: {e}"))?;
    let names = archive
        .file_names()
        .map(|n| n.map(|n| n.into_owned()))
        .collect::<Result<Vec<String>, _>>()
        .map_err(|e| format!("an unreadable ZIP directory: {e}"))?;
    let pickle_name = names
        .iter()
        .find(|n| n.ends_with("/data.pkl") || *n == "data.pkl")
        .ok_or("a ZIP archive without data.pkl: not a torch.save file")?
        .clone();
    let prefix = &pickle_name[..pickle_name.len() - "data.pkl".len()];
    let max = limits.file_bytes;
    let mut read_entry = |name: &str| -> Result<Option<Vec<u8>>, String> {
        let mut entry = match archive.by_name(name) {
            Ok(e) => e,
            Err(zip::result::ZipError::FileNotFound) => return Ok(None),
            Err(e) => return Err(format!("{name}: {e}")),
        };
        if entry.size() > max {
            return Err(format!("{name}: declares {} bytes", entry.size()));
        }
        // Read no more than the bound, whatever the entry declares (a deflate stream can
        // inflate beyond its declared size).
        let mut out = Vec::with_capacity(entry.size() as usize);
        (&mut entry)
            .take(max + 1)
            .read_to_end(&mut out)
            .map_err(|e| format!("{name}: {e}"))?;
        if out.len() as u64 > max {
            return Err(format!("{name}: inflates to more than {max} bytes"));
        }
        Ok(Some(out))
    };
    let little_endian = match read_entry(&format!("{prefix}byteorder"))? {
        None => true,
        Some(b) if b == b"little" => true,
        Some(b) if b == b"big" => false,
        Some(b) => {
            return Err(format!(
                "byteorder record {:?}",
                String::from_utf8_lossy(&b)
            ));
        }
    };
    let pickle = read_entry(&pickle_name)?.expect("listed above");
    let (root, _) = Unpickler::new(&pickle, limits.values).run()?;
    let mut storages = HashMap::new();
    for key in root.storage_keys() {
        if storages.contains_key(key) {
            continue;
        }
        let data = read_entry(&format!("{prefix}data/{key}"))?
            .ok_or_else(|| format!("the storage {key} is missing"))?;
        storages.insert(key.to_string(), data);
    }
    Ok(Opened {
        root,
        storages,
        little_endian,
    })
}

fn open_legacy(bytes: &[u8], limits: Limits) -> Result<Opened, String> {
    const MAGIC: i64 = 0x1950a86a20f9469cfc6c_u128 as i64;
    let mut at = 0;
    let mut next = |what: &str| -> Result<Value, String> {
        let (value, used) = Unpickler::new(&bytes[at..], limits.values)
            .run()
            .map_err(|e| format!("legacy format, {what}: {e}"))?;
        at += used;
        Ok(value)
    };
    match next("magic number")? {
        Value::Int(m) if m == MAGIC => {}
        _ => return Err("a pickle, but not a torch.save file (no magic number)".into()),
    }
    match next("protocol version")? {
        Value::Int(1001) => {}
        v => return Err(format!("legacy protocol {v:?}; this reader knows 1001")),
    }
    let little_endian = match next("system information")? {
        Value::Dict(items) => items
            .iter()
            .find(|(k, _)| matches!(k, Value::Str(s) if s == "little_endian"))
            .map(|(_, v)| !matches!(v, Value::Bool(false)))
            .unwrap_or(true),
        _ => return Err("legacy format: system information is not a dictionary".into()),
    };
    let root = next("the saved value")?;
    let keys = match next("storage keys")? {
        Value::List(keys) => keys,
        _ => return Err("legacy format: the storage keys are not a list".into()),
    };
    let wanted: std::collections::HashSet<&str> = root.storage_keys().into_iter().collect();
    // Each storage, in the order of the keys: an 8-byte little-endian element count, then
    // the elements, of the type the tensor referring to it names.
    let sizes: HashMap<&str, usize> = root
        .tensor_refs()
        .map(|t| (t.storage.key.as_str(), t.storage.dtype.size()))
        .collect();
    let mut storages = HashMap::new();
    for key in keys {
        let Value::Str(key) = key else {
            return Err("legacy format: a storage key is not a string".into());
        };
        let size = *sizes
            .get(key.as_str())
            .ok_or_else(|| format!("legacy format: storage {key} belongs to no tensor"))?;
        let count = bytes
            .get(at..at + 8)
            .ok_or("legacy format: truncated before a storage")?;
        let count = u64::from_le_bytes(count.try_into().expect("8 bytes"));
        let len = usize::try_from(count)
            .ok()
            .and_then(|c| c.checked_mul(size))
            .filter(|&l| l <= bytes.len())
            .ok_or_else(|| format!("legacy format: storage {key} declares {count} elements"))?;
        let data = bytes
            .get(at + 8..at + 8 + len)
            .ok_or_else(|| format!("legacy format: storage {key} is truncated"))?;
        if wanted.contains(key.as_str()) {
            storages.insert(key.clone(), data.to_vec());
        }
        at += 8 + len;
    }
    if let Some(missing) = wanted.iter().find(|k| !storages.contains_key(**k)) {
        return Err(format!("legacy format: the storage {missing} is missing"));
    }
    Ok(Opened {
        root,
        storages,
        little_endian,
    })
}

/// A storage the pickle refers to by persistent id.
#[derive(Clone, Debug, PartialEq)]
struct StorageRef {
    dtype: DType,
    key: String,
    numel: usize,
}

/// What `_rebuild_tensor_v2` was called with.
#[derive(Clone, Debug, PartialEq)]
struct TensorRef {
    storage: StorageRef,
    offset: usize,
    shape: Vec<usize>,
    stride: Vec<usize>,
}

impl TensorRef {
    /// The tensor's values from its storage's bytes, following offset and strides; every
    /// element must lie inside the storage.
    fn materialize(
        self,
        data: &[u8],
        little_endian: bool,
        max_elements: usize,
    ) -> Result<Tensor, String> {
        let size = self.storage.dtype.size();
        let storage_bytes = self.storage.numel.checked_mul(size);
        if storage_bytes != Some(data.len()) {
            return Err(format!(
                "the storage {} holds {} bytes, its {} {:?} elements need {}",
                self.storage.key,
                data.len(),
                self.storage.numel,
                self.storage.dtype,
                storage_bytes.map_or("more than memory holds".into(), |b| b.to_string())
            ));
        }
        if self.shape.len() > MAX_RANK {
            return Err(format!("a tensor of {} dimensions", self.shape.len()));
        }
        let count = self
            .shape
            .iter()
            .try_fold(1usize, |n, &d| n.checked_mul(d))
            .filter(|&n| n <= max_elements)
            .ok_or_else(|| format!("a tensor of size {:?}: too many elements", self.shape))?;
        if count > 0 {
            // The last element's storage index bounds all others (strides are non-negative).
            let last = self
                .shape
                .iter()
                .zip(&self.stride)
                .try_fold(self.offset, |at, (&n, &s)| {
                    (n - 1).checked_mul(s).and_then(|d| at.checked_add(d))
                });
            if last.is_none_or(|l| l >= self.storage.numel) {
                return Err(format!(
                    "a tensor of size {:?}, stride {:?} and offset {} reaches outside its storage of {} elements",
                    self.shape, self.stride, self.offset, self.storage.numel
                ));
            }
        }
        // The storage index of every element, in row-major order (in range, checked above).
        let mut indices = Vec::with_capacity(count);
        indices.push(self.offset);
        for (&n, &s) in self.shape.iter().zip(&self.stride) {
            indices = indices
                .iter()
                .flat_map(|&base| (0..n).map(move |i| base + i * s))
                .collect();
        }
        debug_assert_eq!(indices.len(), count);
        let values = indices
            .into_iter()
            .map(|i| {
                self.storage
                    .dtype
                    .decode(&data[i * size..(i + 1) * size], little_endian)
                    .ok_or_else(|| format!("the integer at {i} is too large for an f64"))
            })
            .collect::<Result<Vec<f64>, String>>()?;
        Ok(Tensor {
            dtype: self.storage.dtype,
            shape: self.shape,
            values,
        })
    }
}

/// A value on the unpickler's stack.
#[derive(Clone, Debug, PartialEq)]
enum Value {
    None,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Bytes(Vec<u8>),
    Tuple(Vec<Value>),
    List(Vec<Value>),
    Dict(Vec<(Value, Value)>),
    Global(String, String),
    Storage(StorageRef),
    Tensor(TensorRef),
}

impl Value {
    fn into_tensor(self) -> Result<TensorRef, String> {
        match self {
            Value::Tensor(t) => Ok(t),
            Value::Dict(_) => Err(
                "holds a dictionary (a state dict?), not a tensor; save the tensor itself".into(),
            ),
            other => Err(format!("holds {}, not a tensor", other.describe())),
        }
    }

    fn describe(&self) -> String {
        match self {
            Value::None => "None".into(),
            Value::Bool(_) => "a bool".into(),
            Value::Int(_) => "an int".into(),
            Value::Float(_) => "a float".into(),
            Value::Str(_) => "a string".into(),
            Value::Bytes(_) => "bytes".into(),
            Value::Tuple(_) => "a tuple".into(),
            Value::List(_) => "a list".into(),
            Value::Dict(_) => "a dictionary".into(),
            Value::Global(m, n) => format!("{m}.{n}"),
            Value::Storage(_) => "a storage".into(),
            Value::Tensor(_) => "a tensor".into(),
        }
    }

    fn as_usize(&self, what: &str) -> Result<usize, String> {
        match self {
            Value::Int(v) if *v >= 0 => Ok(*v as usize),
            other => Err(format!("{what} is {}", other.describe())),
        }
    }

    fn as_usizes(&self, what: &str) -> Result<Vec<usize>, String> {
        match self {
            Value::Tuple(items) => items.iter().map(|v| v.as_usize(what)).collect(),
            other => Err(format!("{what} is {}, not a tuple", other.describe())),
        }
    }
}

/// A value on the unpickler's stack or in its memo, with what it costs: how deeply it nests
/// and how many values (counting every 64 bytes of a string as one) it holds. The costs are
/// kept beside the values so that no check has to walk a value (which a hostile nesting would
/// make recursive).
#[derive(Clone, Debug)]
struct Slot {
    value: Value,
    depth: usize,
    weight: usize,
}

impl Slot {
    fn leaf(value: Value) -> Slot {
        let bytes = match &value {
            Value::Str(s) => s.len(),
            Value::Bytes(b) => b.len(),
            Value::Global(m, n) => m.len() + n.len(),
            _ => 0,
        };
        Slot {
            value,
            depth: 0,
            weight: 1 + bytes / 64,
        }
    }
}

/// The pickle opcodes `torch.save` emits (protocol 2) and the few later ones a re-saved file
/// may hold. Their meaning is the Python `pickle` module's.
struct Unpickler<'a> {
    bytes: &'a [u8],
    at: usize,
    stack: Vec<Slot>,
    marks: Vec<usize>,
    memo: HashMap<u32, Slot>,
    /// Values built or copied so far, against `max_values`.
    built: usize,
    max_values: usize,
}

impl<'a> Unpickler<'a> {
    fn new(bytes: &'a [u8], max_values: usize) -> Self {
        Self {
            bytes,
            at: 0,
            stack: Vec::new(),
            marks: Vec::new(),
            memo: HashMap::new(),
            built: 0,
            max_values,
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| format!("the pickle is truncated at byte {}", self.at))?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }

    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }

    fn le<const N: usize>(&mut self) -> Result<[u8; N], String> {
        Ok(self.take(N)?.try_into().expect("N bytes"))
    }

    fn line(&mut self) -> Result<String, String> {
        let rest = &self.bytes[self.at..];
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("an unterminated GLOBAL")?;
        let text = String::from_utf8(rest[..end].to_vec()).map_err(|_| "a non-UTF-8 GLOBAL")?;
        self.at += end + 1;
        Ok(text)
    }

    fn text(&mut self, n: usize) -> Result<String, String> {
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| "a string that is not UTF-8".into())
    }

    /// Counts `weight` more values built or copied, refusing a pickle that builds too many.
    fn charge(&mut self, weight: usize) -> Result<(), String> {
        self.built = self.built.saturating_add(weight);
        if self.built > self.max_values {
            return Err(format!(
                "the pickle builds more than {} values (at byte {}); a saved tensor builds a few dozen",
                self.max_values, self.at
            ));
        }
        Ok(())
    }

    /// Refuses a value nested deeper than [`MAX_DEPTH`].
    fn check_depth(&self, depth: usize) -> Result<(), String> {
        if depth > MAX_DEPTH {
            return Err(format!(
                "values nested more than {MAX_DEPTH} deep (at byte {})",
                self.at
            ));
        }
        Ok(())
    }

    fn push(&mut self, slot: Slot) -> Result<(), String> {
        self.check_depth(slot.depth)?;
        self.stack.push(slot);
        Ok(())
    }

    fn push_leaf(&mut self, value: Value) -> Result<(), String> {
        let slot = Slot::leaf(value);
        self.charge(slot.weight)?;
        self.push(slot)
    }

    /// Pushes the value `make` builds of `items` (already counted).
    fn push_container(
        &mut self,
        items: Vec<Slot>,
        make: impl FnOnce(Vec<Value>) -> Value,
    ) -> Result<(), String> {
        self.charge(1)?;
        let depth = 1 + items.iter().map(|s| s.depth).max().unwrap_or(0);
        let weight = 1 + items.iter().map(|s| s.weight).sum::<usize>();
        let value = make(items.into_iter().map(|s| s.value).collect());
        self.push(Slot {
            value,
            depth,
            weight,
        })
    }

    fn pop(&mut self) -> Result<Slot, String> {
        self.stack
            .pop()
            .ok_or_else(|| "the pickle's stack ran empty".into())
    }

    /// The values above the last mark, removing the mark.
    fn pop_mark(&mut self) -> Result<Vec<Slot>, String> {
        let mark = self.marks.pop().ok_or("no MARK to close")?;
        if mark > self.stack.len() {
            return Err("a MARK above the stack".into());
        }
        Ok(self.stack.split_off(mark))
    }

    /// Adds `items` to the container on top of the stack with `add`, keeping its costs.
    fn extend_top(
        &mut self,
        items: Vec<Slot>,
        add: impl FnOnce(&mut Value, Vec<Value>) -> Result<(), String>,
    ) -> Result<(), String> {
        let depth = items.iter().map(|s| s.depth + 1).max().unwrap_or(0);
        let weight: usize = items.iter().map(|s| s.weight).sum();
        let top = self
            .stack
            .last_mut()
            .ok_or("the pickle's stack ran empty")?;
        add(&mut top.value, items.into_iter().map(|s| s.value).collect())?;
        top.depth = top.depth.max(depth);
        top.weight = top.weight.saturating_add(weight);
        let depth = top.depth;
        self.check_depth(depth)
    }

    fn memo_get(&mut self, key: u32) -> Result<(), String> {
        let slot = self
            .memo
            .get(&key)
            .cloned()
            .ok_or_else(|| format!("memo entry {key} was never stored"))?;
        self.charge(slot.weight)?;
        self.push(slot)
    }

    fn memo_put(&mut self, key: u32) -> Result<(), String> {
        let slot = self.stack.last().ok_or("PUT on an empty stack")?.clone();
        self.charge(slot.weight)?;
        self.memo.insert(key, slot);
        Ok(())
    }

    /// Runs to STOP; returns the value and the bytes it used.
    fn run(mut self) -> Result<(Value, usize), String> {
        loop {
            let op = self.u8()?;
            match op {
                0x80 => {
                    let protocol = self.u8()?;
                    if protocol > 5 {
                        return Err(format!("pickle protocol {protocol}"));
                    }
                }
                0x95 => {
                    self.le::<8>()?; // FRAME: a length hint
                }
                b'.' => {
                    let v = self.pop()?;
                    return Ok((v.value, self.at));
                }
                b'(' => {
                    if self.marks.len() >= MAX_DEPTH {
                        return Err(format!("more than {MAX_DEPTH} open MARKs"));
                    }
                    self.marks.push(self.stack.len());
                }
                b'N' => self.push_leaf(Value::None)?,
                0x88 => self.push_leaf(Value::Bool(true))?,
                0x89 => self.push_leaf(Value::Bool(false))?,
                b'K' => {
                    let v = self.u8()?;
                    self.push_leaf(Value::Int(i64::from(v)))?;
                }
                b'M' => {
                    let v = u16::from_le_bytes(self.le()?);
                    self.push_leaf(Value::Int(i64::from(v)))?;
                }
                b'J' => {
                    let v = i32::from_le_bytes(self.le()?);
                    self.push_leaf(Value::Int(i64::from(v)))?;
                }
                0x8a => {
                    // LONG1: little-endian two's complement of n bytes.
                    let n = self.u8()? as usize;
                    let b = self.take(n)?;
                    let v = if n == 0 {
                        0
                    } else if n <= 16 {
                        let mut wide = [if b[n - 1] & 0x80 != 0 { 0xff } else { 0 }; 16];
                        wide[..n].copy_from_slice(b);
                        let v = i128::from_le_bytes(wide);
                        // The legacy magic number needs 80 bits; it is compared truncated.
                        v as i64
                    } else {
                        return Err(format!("an integer of {n} bytes"));
                    };
                    self.push_leaf(Value::Int(v))?;
                }
                b'G' => {
                    let v = f64::from_be_bytes(self.le()?);
                    self.push_leaf(Value::Float(v))?;
                }
                b'X' => {
                    let n = u32::from_le_bytes(self.le()?) as usize;
                    let s = self.text(n)?;
                    self.push_leaf(Value::Str(s))?;
                }
                0x8c => {
                    let n = self.u8()? as usize;
                    let s = self.text(n)?;
                    self.push_leaf(Value::Str(s))?;
                }
                0x8d => {
                    let n = u64::from_le_bytes(self.le()?);
                    let n = usize::try_from(n).map_err(|_| "a string too long")?;
                    let s = self.text(n)?;
                    self.push_leaf(Value::Str(s))?;
                }
                b'U' | b'C' => {
                    let n = self.u8()? as usize;
                    let b = self.take(n)?.to_vec();
                    self.push_leaf(Value::Bytes(b))?;
                }
                b'T' | b'B' => {
                    let n = u32::from_le_bytes(self.le()?) as usize;
                    let b = self.take(n)?.to_vec();
                    self.push_leaf(Value::Bytes(b))?;
                }
                b'}' => self.push_leaf(Value::Dict(Vec::new()))?,
                b']' => self.push_leaf(Value::List(Vec::new()))?,
                b')' => self.push_leaf(Value::Tuple(Vec::new()))?,
                b't' => {
                    let items = self.pop_mark()?;
                    self.push_container(items, Value::Tuple)?;
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    if self.stack.len() < n {
                        return Err("a TUPLE of more items than the stack holds".into());
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.push_container(items, Value::Tuple)?;
                }
                b'q' => {
                    let k = self.u8()?;
                    self.memo_put(u32::from(k))?;
                }
                b'r' => {
                    let k = u32::from_le_bytes(self.le()?);
                    self.memo_put(k)?;
                }
                0x94 => {
                    let k = self.memo.len() as u32;
                    self.memo_put(k)?;
                }
                b'h' => {
                    let k = self.u8()?;
                    self.memo_get(u32::from(k))?;
                }
                b'j' => {
                    let k = u32::from_le_bytes(self.le()?);
                    self.memo_get(k)?;
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    self.push_leaf(Value::Global(module, name))?;
                }
                0x93 => {
                    let name = self.pop()?.value;
                    let module = self.pop()?.value;
                    match (module, name) {
                        (Value::Str(m), Value::Str(n)) => self.push_leaf(Value::Global(m, n))?,
                        _ => return Err("STACK_GLOBAL of non-strings".into()),
                    }
                }
                b'Q' => {
                    let pid = self.pop()?;
                    let storage = Value::Storage(storage_ref(pid.value)?);
                    self.push_container(Vec::new(), |_| storage)?;
                }
                b'R' => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let v = reduce(callable.value, args.value)?;
                    self.push_container(Vec::new(), |_| v)?;
                }
                b'a' => {
                    let v = self.pop()?;
                    self.extend_top(vec![v], |top, vs| match top {
                        Value::List(items) => {
                            items.extend(vs);
                            Ok(())
                        }
                        _ => Err("APPEND to a non-list".into()),
                    })?;
                }
                b'e' => {
                    let vs = self.pop_mark()?;
                    self.extend_top(vs, |top, vs| match top {
                        Value::List(items) => {
                            items.extend(vs);
                            Ok(())
                        }
                        _ => Err("APPENDS to a non-list".into()),
                    })?;
                }
                b's' | b'u' => {
                    let kvs = if op == b's' {
                        let v = self.pop()?;
                        let k = self.pop()?;
                        vec![k, v]
                    } else {
                        self.pop_mark()?
                    };
                    if kvs.len() % 2 != 0 {
                        return Err("SETITEMS with an odd number of items".into());
                    }
                    self.extend_top(kvs, |top, kvs| {
                        let Value::Dict(items) = top else {
                            return Err("SETITEM on a non-dictionary".into());
                        };
                        let mut it = kvs.into_iter();
                        while let (Some(k), Some(v)) = (it.next(), it.next()) {
                            items.push((k, v));
                        }
                        Ok(())
                    })?;
                }
                b'b' => {
                    // BUILD: a state dict is an OrderedDict with a `_metadata` attribute
                    // (each module's version), which the tensors do not need.
                    self.pop()?;
                    match self.stack.last() {
                        Some(Slot {
                            value: Value::Dict(_),
                            ..
                        }) => {}
                        _ => return Err("BUILD of anything but a dictionary".into()),
                    }
                }
                other => {
                    return Err(format!(
                        "pickle opcode 0x{other:02x} at byte {} is not one torch.save writes for a tensor",
                        self.at - 1
                    ));
                }
            }
        }
    }
}

/// A persistent id `('storage', torch.XStorage, key, location, numel[, view])`.
fn storage_ref(pid: Value) -> Result<StorageRef, String> {
    let Value::Tuple(items) = pid else {
        return Err(format!("a persistent id that is {}", pid.describe()));
    };
    match items.as_slice() {
        [
            Value::Str(kind),
            Value::Global(module, class),
            Value::Str(key),
            _location,
            numel,
            rest @ ..,
        ] if kind == "storage" => {
            if module != "torch" {
                return Err(format!("a storage of class {module}.{class}"));
            }
            let dtype = DType::from_storage_class(class)
                .ok_or_else(|| format!("a storage of class torch.{class}"))?;
            if rest.iter().any(|v| *v != Value::None) {
                return Err("a storage view (PyTorch before 0.4); re-save the tensor".into());
            }
            Ok(StorageRef {
                dtype,
                key: key.clone(),
                numel: numel.as_usize("the storage's size")?,
            })
        }
        _ => Err("a persistent id that is not a storage".into()),
    }
}

/// The only calls the pickle may make.
fn reduce(callable: Value, args: Value) -> Result<Value, String> {
    let Value::Global(module, name) = &callable else {
        return Err(format!("REDUCE of {}", callable.describe()));
    };
    let Value::Tuple(args) = args else {
        return Err(format!("{module}.{name} called with {}", args.describe()));
    };
    match (module.as_str(), name.as_str()) {
        ("collections", "OrderedDict") if args.is_empty() => Ok(Value::Dict(Vec::new())),
        ("torch._utils", "_rebuild_tensor_v2" | "_rebuild_tensor") if args.len() >= 4 => {
            let Value::Storage(storage) = &args[0] else {
                return Err(format!("{name} of {}, not a storage", args[0].describe()));
            };
            let shape = args[2].as_usizes("the tensor's size")?;
            let stride = args[3].as_usizes("the tensor's stride")?;
            if shape.len() != stride.len() {
                return Err(format!("a tensor of size {shape:?} with stride {stride:?}"));
            }
            Ok(Value::Tensor(TensorRef {
                storage: storage.clone(),
                offset: args[1].as_usize("the storage offset")?,
                shape,
                stride,
            }))
        }
        _ => Err(format!(
            "calls {module}.{name}, which a saved tensor does not need; refusing to run it"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Protocol-2 pickle of `_rebuild_tensor_v2(storage, 0, (3,), (1,), False, OrderedDict())`
    /// with a DoubleStorage of key "0", as torch.save writes it.
    fn tensor_pickle() -> Vec<u8> {
        let mut p = vec![0x80, 2];
        p.extend(b"ctorch._utils\n_rebuild_tensor_v2\n(");
        p.extend(b"(X\x07\0\0\0storage");
        p.extend(b"ctorch\nDoubleStorage\n");
        p.extend(b"X\x01\0\0\0\x30X\x03\0\0\0cpuK\x03t"); // key "0", location "cpu", 3 elements
        p.extend(b"QK\x00K\x03\x85K\x01\x85\x89");
        p.extend(b"ccollections\nOrderedDict\n)R");
        p.extend(b"tR.");
        p
    }

    #[test]
    fn the_unpickler_rebuilds_a_tensor_reference() {
        let (v, used) = Unpickler::new(&tensor_pickle(), TENSOR_FILE.values)
            .run()
            .unwrap();
        assert_eq!(used, tensor_pickle().len());
        let t = v.into_tensor().unwrap();
        assert_eq!(t.storage.dtype, DType::Float64);
        assert_eq!((t.shape, t.stride, t.offset), (vec![3], vec![1], 0));
        let data: Vec<u8> = [0.5f64, -1.25, 7.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let t = Unpickler::new(&tensor_pickle(), TENSOR_FILE.values)
            .run()
            .unwrap()
            .0;
        let t = t
            .into_tensor()
            .unwrap()
            .materialize(&data, true, TENSOR_FILE.elements)
            .unwrap();
        assert_eq!(t.values, vec![0.5, -1.25, 7.0]);
    }

    #[test]
    fn other_callables_and_damage_are_refused_by_name() {
        let mut evil = vec![0x80, 2];
        evil.extend(b"cos\nsystem\nX\x02\0\0\0lsR.");
        let e = Unpickler::new(&evil, TENSOR_FILE.values).run().unwrap_err();
        assert!(e.contains("os.system"), "{e}");
        let p = tensor_pickle();
        let e = Unpickler::new(&p[..p.len() - 5], TENSOR_FILE.values)
            .run()
            .unwrap_err();
        assert!(e.contains("truncated"), "{e}");
        assert!(
            parse(b"hello")
                .unwrap_err()
                .contains("not a torch.save file")
        );
        let short = Unpickler::new(&p, TENSOR_FILE.values)
            .run()
            .unwrap()
            .0
            .into_tensor()
            .unwrap();
        let e = short
            .materialize(&[0; 16], true, TENSOR_FILE.elements)
            .unwrap_err();
        assert!(e.contains("need 24"), "{e}");
    }

    #[test]
    fn strides_and_offsets_select_the_elements() {
        let t = TensorRef {
            storage: StorageRef {
                dtype: DType::Int16,
                key: "0".into(),
                numel: 6,
            },
            offset: 1,
            shape: vec![2, 2],
            stride: vec![1, 2],
        };
        let data: Vec<u8> = (0i16..6).flat_map(|v| v.to_be_bytes()).collect();
        let t = t.materialize(&data, false, TENSOR_FILE.elements).unwrap();
        assert_eq!(t.values, vec![1.0, 3.0, 2.0, 4.0]);
    }
}
