//! The paper's audio baseline, "Pre. audio": each episode's clip, mixed to mono, resampled to
//! 16 kHz and normalised as data2vec's feature extractor does, through a frozen data2vec audio
//! model; its last hidden state mean-pooled over time (768 values for data2vec-audio-base),
//! then the paper's linear probe. The model never trains; each WAV is checked against its
//! row's checksum as it is read.

use super::data2vec::load_data2vec;
use super::run::RunError;
use super::{row_of, rows, rows_by_episode};
use crate::dataset::{Layout, Metadata, Record};
use crate::features::resample;
use aurl_models::Data2VecAudio;
use aurl_models::data2vec::{SAMPLE_RATE, normalise_waveform};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use std::collections::HashMap;
use std::path::Path;

/// Clips that go through the model in one pass: four 4 s clips keep its largest activation
/// (the first convolution's, 512 channels at 3.2 kHz) near 100 MB.
pub const CLIPS_A_PASS: usize = 4;

/// The model and a dataset's clips, ready to give features.
pub struct AudioFeatures {
    model: Data2VecAudio,
    layout: Layout,
    metadata: Metadata,
    rows: HashMap<usize, Record>,
}

impl AudioFeatures {
    /// The data2vec model of `weights` (a Hugging Face snapshot's directory or a weights file)
    /// and the clips of the dataset `dir`, whose metadata is `metadata`.
    pub fn open(
        weights: &Path,
        dir: &Path,
        metadata: &Metadata,
        device: &Device,
    ) -> Result<Self, RunError> {
        let layout = Layout::new(dir);
        let (model, _) = load_data2vec(weights, device)?;
        let rows = rows_by_episode(&layout, metadata)?;
        Ok(AudioFeatures {
            model: model.valid(),
            layout,
            metadata: metadata.clone(),
            rows,
        })
    }

    /// Episode `episode`'s clip as the model reads it: the microphones' mean, at 16 kHz,
    /// normalised.
    fn waveform(&self, episode: usize) -> Result<Vec<f32>, RunError> {
        let row = row_of(&self.rows, &self.layout, episode)?;
        let path = self.layout.audio(episode);
        let invalid = |detail: String| RunError::Format {
            path: path.clone(),
            detail,
        };
        let bytes = crate::dataset::read_episode_wav(&self.layout, &self.metadata, row)
            .map_err(&invalid)?;
        let audio = aurl_gym::decode_wav(&bytes).map_err(&invalid)?;
        let channels = audio.channels.len().max(1) as f32;
        let mono: Vec<f32> = (0..audio.len())
            .map(|i| audio.channels.iter().map(|c| c[i]).sum::<f32>() / channels)
            .collect();
        let at_16k = resample(&[mono], audio.sample_rate, SAMPLE_RATE)
            .map_err(|e| invalid(e.to_string()))?
            .remove(0);
        Ok(normalise_waveform(&at_16k))
    }

    /// The pooled features of each of `episodes`, [`CLIPS_A_PASS`] clips through the model at
    /// once.
    pub fn features(&self, episodes: &[usize], device: &Device) -> Result<Vec<Vec<f32>>, RunError> {
        let mut out = Vec::with_capacity(episodes.len());
        for chunk in episodes.chunks(CLIPS_A_PASS) {
            let clips = chunk
                .iter()
                .map(|&e| self.waveform(e))
                .collect::<Result<Vec<_>, _>>()?;
            // Every clip of a dataset has its length.
            let samples = clips[0].len();
            let data: Vec<f32> = clips.into_iter().flatten().collect();
            let x = Tensor::<2>::from_data(TensorData::new(data, [chunk.len(), samples]), device);
            out.extend(rows(self.model.pooled(x)));
        }
        Ok(out)
    }
}
