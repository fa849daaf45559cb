//! Weights published by others, as they publish them: a `torch.save` state dict (`.pth`,
//! `pytorch_model.bin`) or safetensors, told apart by their first bytes rather than their
//! names. A state dict goes through the bounded reader ([`crate::torchfile`]), which
//! interprets its pickle and never runs it, and becomes the bytes of a safetensors file in
//! f32, so that one loader ([`super::checkpoint::load_into`]) checks every network's tensors
//! by name and shape whatever the file was.

use super::checkpoint::{self, CheckpointError};
use crate::torchfile::DType;
use safetensors::{Dtype, tensor::TensorView};
use std::path::Path;

/// Whether `bytes` are a `torch.save` file (a ZIP archive or a pickle stream) rather than
/// safetensors (which starts with its header's length, little-endian, then `{`).
fn is_torch_save(bytes: &[u8]) -> bool {
    bytes.starts_with(b"PK\x03\x04") || bytes.starts_with(b"\x80")
}

/// The bytes of the weights file at `path` as safetensors: as they are, or a `torch.save`
/// state dict's floating-point tensors converted to f32 (integer ones, BatchNorm's
/// `num_batches_tracked`, left out).
pub fn safetensors_bytes(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    let bytes = checkpoint::read(path)?;
    if !is_torch_save(&bytes) {
        return Ok(bytes);
    }
    let format = |detail: String| CheckpointError::Format {
        path: path.to_path_buf(),
        detail,
    };
    let tensors = crate::torchfile::parse_state_dict(&bytes).map_err(format)?;
    let data: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .filter(|(_, t)| {
            matches!(
                t.dtype,
                DType::Float32 | DType::Float64 | DType::Float16 | DType::BFloat16
            )
        })
        .map(|(name, t)| {
            let bytes = t
                .values
                .iter()
                .flat_map(|&v| (v as f32).to_le_bytes())
                .collect();
            (name, t.shape, bytes)
        })
        .collect();
    let views = data
        .iter()
        .map(|(name, shape, bytes)| {
            TensorView::new(Dtype::F32, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| format(format!("{name}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    safetensors::serialize(views, None).map_err(|e| format(e.to_string()))
}
