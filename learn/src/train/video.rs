//! The paper's video baseline, "Pre. video": each episode's stored frames (`aurl collect
//! --frames 5`) through a frozen ImageNet ResNet-18, the frames' 512-d pooled features
//! concatenated in time order (2 560 values for five), then the paper's linear probe. The
//! network never trains and runs in inference mode (BatchNorm on ImageNet's statistics); the
//! frames are checked against their rows' checksums as they are read.

use super::imagenet::load_resnet18_file;
use super::run::RunError;
use super::{row_of, rows, rows_by_episode};
use crate::dataset::{FrameSpec, Layout, Metadata, Record, read_frames};
use aurl_models::ResNet18;
use aurl_models::resnet18::normalised_images;
use burn::module::Module;
use burn::tensor::Device;
use std::collections::HashMap;
use std::path::Path;

/// Episodes whose frames go through the network in one pass: 40 frames of 224 x 224 keep its
/// largest activation near 130 MB, where the probe's batch of 1 024 would ask for gigabytes.
pub const EPISODES_A_PASS: usize = 8;

/// The network and a dataset's frames, ready to give features.
pub struct VideoFeatures {
    net: ResNet18,
    layout: Layout,
    frames: FrameSpec,
    rows: HashMap<usize, Record>,
}

impl VideoFeatures {
    /// The ResNet-18 of `weights` and the frames of the dataset `dir` (whose metadata is
    /// `metadata`); refuses a dataset that stores none, saying how to collect them.
    pub fn open(
        weights: &Path,
        dir: &Path,
        metadata: &Metadata,
        device: &Device,
    ) -> Result<Self, RunError> {
        let layout = Layout::new(dir);
        let frames = metadata.frames.ok_or_else(|| RunError::Format {
            path: layout.metadata(),
            detail: "stores no frames, which Pre. video reads: collect the dataset with --frames 5"
                .into(),
        })?;
        let (net, _) = load_resnet18_file(weights, device)?;
        let rows = rows_by_episode(&layout, metadata)?;
        Ok(VideoFeatures {
            net: net.valid(),
            layout,
            frames,
            rows,
        })
    }

    /// The features of each of `episodes`: its frames' pooled features, concatenated in time
    /// order, [`EPISODES_A_PASS`] episodes through the network at once.
    pub fn features(&self, episodes: &[usize], device: &Device) -> Result<Vec<Vec<f32>>, RunError> {
        let (count, w, h) = (
            self.frames.count,
            self.frames.width as usize,
            self.frames.height as usize,
        );
        let mut out = Vec::with_capacity(episodes.len());
        for chunk in episodes.chunks(EPISODES_A_PASS) {
            let mut pictures = Vec::with_capacity(chunk.len() * count);
            for &episode in chunk {
                let row = row_of(&self.rows, &self.layout, episode)?;
                pictures.extend(read_frames(&self.layout, &self.frames, row)?);
            }
            let views: Vec<&[u8]> = pictures.iter().map(Vec::as_slice).collect();
            let x = normalised_images(&views, w, h, device).expect("read_frames checked the size");
            // Each episode's frames are consecutive rows: one row of all of them concatenated.
            let features = self.net.features(x);
            let width = features.dims()[1];
            out.extend(rows(features.reshape([chunk.len(), width * count])));
        }
        Ok(out)
    }
}
