//! What the training tests share.

use aurl_models::{ByolConfig, EncoderConfig, Representation};

/// A width-reduced BYOL (4/8/16/32 channels) on two microphones: seconds on a CPU.
pub fn small_byol() -> ByolConfig {
    ByolConfig {
        encoder: EncoderConfig {
            in_channels: 2,
            width: 0.0625,
        },
        representation: Representation::Pooled,
    }
}
