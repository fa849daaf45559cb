//! The two views of each BYOL sample, by the paper's variants, and the batches they make:
//!
//! - `aurl`: one recording, cropped twice;
//! - `act`: two different recordings of the same action, whole;
//! - `aa`: two recordings of the same action, each cropped.
//!
//! - `all`: `aurl`'s views of every task's recordings together ([`Pool`] of several caches);
//!   the one- and two-microphone tasks share one two-channel encoder through [`widen`].
//!
//! Features are normalised per channel by the statistics given (the pretraining set's),
//! then cropped. Every sample's crops draw from a generator seeded by the run's seed, the epoch,
//! the sample and the view, so that a batch is the same whichever thread builds it and after a
//! resume.

use super::crop::{CropConfig, random_resized_crop, resize_box, sample_box};
use crate::features::stats::{Moments, channel_stats};
use crate::features::{ChannelStats, FeatureCache};
use burn::tensor::{Device, Tensor, TensorData};
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use thiserror::Error;

#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    Aurl,
    Act,
    Aa,
    All,
}

impl Variant {
    pub fn crops(self) -> bool {
        matches!(self, Variant::Aurl | Variant::Aa | Variant::All)
    }

    /// Whether it pretrains on several tasks' datasets at once.
    pub fn pools_tasks(self) -> bool {
        self == Variant::All
    }

    /// Whether its two views are two recordings of one action.
    pub fn pairs_recordings(self) -> bool {
        matches!(self, Variant::Act | Variant::Aa)
    }
}

/// By serde's names (`aurl`, `act`, `aa`, `all`), as `config.toml` spells them.
impl std::str::FromStr for Variant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        aurl_gym::parse_name(s)
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum ViewError {
    #[error(
        "variant {variant:?} pairs two recordings of one action, and action {action} has only one"
    )]
    SingleRecording { variant: Variant, action: usize },
}

/// For each clip (by its index in the cache), the clip of its second view: itself (`aurl`), or
/// another recording of the same action drawn with `rng`.
pub fn pairs<R: Rng + ?Sized>(
    action_ids: &[usize],
    variant: Variant,
    rng: &mut R,
) -> Result<Vec<(usize, usize)>, ViewError> {
    if !variant.pairs_recordings() {
        return Ok((0..action_ids.len()).map(|i| (i, i)).collect());
    }
    let mut by_action: HashMap<usize, Vec<usize>> = HashMap::new();
    for (i, &a) in action_ids.iter().enumerate() {
        by_action.entry(a).or_default().push(i);
    }
    action_ids
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let others: Vec<usize> = by_action[a].iter().copied().filter(|&j| j != i).collect();
            others
                .choose(rng)
                .map(|&j| (i, j))
                .ok_or(ViewError::SingleRecording {
                    variant,
                    action: *a,
                })
        })
        .collect()
}

#[derive(Debug, Error, PartialEq)]
#[error("a clip of {from} channels cannot feed an encoder of {to}: only more channels are made")]
pub struct WidenError {
    pub from: usize,
    pub to: usize,
}

/// A clip of `from` channels as one of `to`, its channels repeated in turn: how the `all`
/// variant's one-microphone tasks (rattling, shaking) feed the two-channel encoder the
/// two-microphone tasks need. Repeating, not padding with zeros: a zero channel has no
/// variance, so per-channel normalisation over the union would be set by the two-microphone
/// tasks alone and the zeros would become a constant that names the task; a repeated channel
/// is sound like the others, and the stem's filters see the contact sound on both inputs.
pub fn widen(clip: &[f32], from: usize, to: usize) -> Result<Vec<f32>, WidenError> {
    if to < from || from == 0 || !clip.len().is_multiple_of(from) {
        return Err(WidenError { from, to });
    }
    let per = clip.len() / from;
    Ok((0..to)
        .flat_map(|c| clip[(c % from) * per..(c % from + 1) * per].iter().copied())
        .collect())
}

/// The generator of one sample's view: the run's seed, the epoch, the sample and the view,
/// mixed so that nearby values give unrelated streams.
pub fn view_rng(seed: u64, epoch: usize, sample: usize, view: u8) -> ChaCha8Rng {
    let mut x = seed ^ 0x9E37_79B9_7F4A_7C15;
    for v in [epoch as u64, sample as u64, u64::from(view)] {
        x = (x ^ v).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 31;
    }
    ChaCha8Rng::seed_from_u64(x)
}

/// The clips a run draws from: one feature cache, or several of one preset (the `all`
/// variant's tasks), each clip [`widen`]ed to the pool's channel count (the most any cache
/// has).
pub struct Pool<'a> {
    caches: Vec<&'a FeatureCache>,
    /// (cache, index in it) of each clip, in pool order.
    clips: Vec<(usize, usize)>,
    channels: usize,
}

#[derive(Debug, Error, PartialEq)]
pub enum PoolError {
    #[error("no clips to draw from")]
    Empty,
    #[error(
        "dataset {index}'s features are of preset {found}, the first dataset's of {expected}: one preset for all"
    )]
    Preset {
        index: usize,
        found: String,
        expected: String,
    },
    #[error(
        "dataset {index} has {found} mel bands where the first has {expected}: one preset for all"
    )]
    Bands {
        index: usize,
        found: usize,
        expected: usize,
    },
    #[error(
        "clips of shapes {first:?} and {other:?} in one batch: only crops (a fixed output size) batch clips of different lengths"
    )]
    Shapes {
        first: [usize; 3],
        other: [usize; 3],
    },
    #[error("a clip of the pool: {0}")]
    Widen(#[from] WidenError),
}

impl<'a> Pool<'a> {
    /// Every clip of every cache, cache by cache.
    pub fn new(caches: Vec<&'a FeatureCache>) -> Result<Self, PoolError> {
        let clips = caches
            .iter()
            .enumerate()
            .flat_map(|(k, c)| (0..c.shape[0]).map(move |i| (k, i)))
            .collect();
        Self::with_clips(caches, clips)
    }

    /// The clips given ((cache, index in it)) of `caches`.
    pub fn with_clips(
        caches: Vec<&'a FeatureCache>,
        clips: Vec<(usize, usize)>,
    ) -> Result<Self, PoolError> {
        let first = caches.first().ok_or(PoolError::Empty)?;
        for (index, c) in caches.iter().enumerate() {
            if c.preset.name != first.preset.name {
                return Err(PoolError::Preset {
                    index,
                    found: c.preset.name.clone(),
                    expected: first.preset.name.clone(),
                });
            }
            if c.shape[2] != first.shape[2] {
                return Err(PoolError::Bands {
                    index,
                    found: c.shape[2],
                    expected: first.shape[2],
                });
            }
        }
        if clips.is_empty() {
            return Err(PoolError::Empty);
        }
        let channels = caches.iter().map(|c| c.shape[1]).max().unwrap_or(1);
        Ok(Pool {
            caches,
            clips,
            channels,
        })
    }

    /// The same clips fed to an encoder of `channels` inputs (one pretrained on the `all`
    /// variant's pool, say), which must be at least the clips' own.
    pub fn widened_to(mut self, channels: usize) -> Result<Self, PoolError> {
        if channels < self.channels {
            return Err(PoolError::Widen(WidenError {
                from: self.channels,
                to: channels,
            }));
        }
        self.channels = channels;
        Ok(self)
    }

    pub fn len(&self) -> usize {
        self.clips.len()
    }

    pub fn is_empty(&self) -> bool {
        self.clips.is_empty()
    }

    /// The encoder's input channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Clip `i`'s shape as the encoder sees it (channels widened).
    pub fn shape(&self, i: usize) -> [usize; 3] {
        let [_, _, bands, frames] = self.caches[self.clips[i].0].shape;
        [self.channels, bands, frames]
    }

    /// The fewest frames of any clip: what a crop's output is sized from.
    pub fn min_frames(&self) -> usize {
        (0..self.len()).map(|i| self.shape(i)[2]).min().unwrap_or(0)
    }

    /// (cache, index in it) of clip `i`.
    pub fn source(&self, i: usize) -> (usize, usize) {
        self.clips[i]
    }

    /// Clip `i`, widened.
    pub fn clip(&self, i: usize) -> Result<Vec<f32>, PoolError> {
        let (k, j) = self.clips[i];
        let cache = self.caches[k];
        Ok(widen(cache.clip(j), cache.shape[1], self.channels)?)
    }

    /// The per-channel statistics of the pool's clips, widened as the clips are (a
    /// one-microphone clip counts towards every channel).
    pub fn stats(&self) -> ChannelStats {
        let widened: Vec<Vec<Moments>> = self
            .clips
            .iter()
            .map(|&(k, j)| {
                let m = &self.caches[k].moments[j];
                (0..self.channels).map(|c| m[c % m.len()]).collect()
            })
            .collect();
        channel_stats(widened.iter().map(Vec::as_slice), self.channels)
    }
}

/// How crop boxes are drawn: per sample and view (sound: every sample its own
/// augmentation), or one box per batch and view, as the reference code's transform applied to a
/// batched tensor does.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Boxes {
    #[default]
    PerSample,
    PerBatch,
}

/// By serde's names (`per-sample`, `per-batch`), as `config.toml` spells them.
impl std::str::FromStr for Boxes {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        aurl_gym::parse_name(s)
    }
}

/// One clip normalised per channel.
pub fn normalised(clip: &[f32], channels: usize, stats: &ChannelStats) -> Vec<f32> {
    let per = clip.len() / channels.max(1);
    clip.iter()
        .enumerate()
        .map(|(k, &x)| {
            let c = k / per;
            let std = if stats.std[c] > 0.0 {
                stats.std[c]
            } else {
                1.0
            };
            ((f64::from(x) - stats.mean[c]) / std) as f32
        })
        .collect()
}

/// How a batch's views are made.
#[derive(Clone, Copy, Debug)]
pub struct ViewConfig<'a> {
    pub stats: &'a ChannelStats,
    pub crop: Option<&'a CropConfig>,
    pub boxes: Boxes,
    pub seed: u64,
    pub epoch: usize,
}

impl<'a> ViewConfig<'a> {
    /// Whole clips, normalised by `stats`: what the probe, the supervised baselines' test
    /// inputs and BatchNorm's recalibration see.
    pub fn whole(stats: &'a ChannelStats) -> Self {
        ViewConfig {
            stats,
            crop: None,
            boxes: Boxes::PerSample,
            seed: 0,
            epoch: 0,
        }
    }
}

/// The sample index no clip has: it seeds each epoch's data order (and same-action pairs).
pub const EPOCH_STREAM: usize = usize::MAX;

/// The batch of `samples` (pairs by pool index) as two tensors (batch, channels, bands,
/// frames), normalised by the statistics and, with a crop, cropped per sample (or batch) and
/// view.
pub fn batch(
    pool: &Pool,
    samples: &[(usize, usize)],
    config: &ViewConfig,
    device: &Device,
) -> Result<(Tensor<4>, Tensor<4>), PoolError> {
    Ok((
        view(pool, samples, 0, config, device)?,
        view(pool, samples, 1, config, device)?,
    ))
}

/// One view (`which`: 0 the first clip of each pair, 1 the second) of a batch, as [`batch`]
/// makes it; with pairs `(i, i)`, the clips `i` themselves (the probe's and the supervised
/// baselines' inputs).
pub fn view(
    pool: &Pool,
    samples: &[(usize, usize)],
    which: u8,
    config: &ViewConfig,
    device: &Device,
) -> Result<Tensor<4>, PoolError> {
    let Some(&(first, _)) = samples.first() else {
        return Err(PoolError::Empty);
    };
    let first_shape = pool.shape(first);
    for &(a, b) in samples {
        let i = if which == 0 { a } else { b };
        let shape = pool.shape(i);
        // Crops of one box need one shape too.
        if shape != first_shape && (config.crop.is_none() || config.boxes == Boxes::PerBatch) {
            return Err(PoolError::Shapes {
                first: first_shape,
                other: shape,
            });
        }
    }
    let [channels, bands, frames] = first_shape;
    let out = config.crop.map_or([bands, frames], |c| c.output);
    let mut data = Vec::with_capacity(samples.len() * channels * out[0] * out[1]);
    // The reference code's one box per batch: seeded by the batch's first sample.
    let batch_box = match (config.crop, config.boxes) {
        (Some(c), Boxes::PerBatch) => {
            let mut rng = view_rng(config.seed, config.epoch, first, which);
            Some(sample_box(bands, frames, c, &mut rng))
        }
        _ => None,
    };
    for &(a, b) in samples {
        let i = if which == 0 { a } else { b };
        let shape = pool.shape(i);
        let clip = normalised(&pool.clip(i)?, channels, config.stats);
        match (config.crop, batch_box) {
            (Some(c), Some(one)) => data.extend(resize_box(&clip, shape, one, c.output)),
            (Some(c), None) => {
                // Seeded by the sample (its first clip) and the view.
                let mut rng = view_rng(config.seed, config.epoch, a, which);
                data.extend(random_resized_crop(&clip, shape, c, &mut rng));
            }
            (None, _) => data.extend(clip),
        }
    }
    Ok(Tensor::<4>::from_data(
        TensorData::new(data, [samples.len(), channels, out[0], out[1]]),
        device,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::stats::clip_moments;

    /// A cache of `n` two-channel 16 x 113 clips, channel 1 offset and scaled.
    fn cache(n: usize) -> FeatureCache {
        cache_of(n, 2, 113)
    }

    /// `n` clips of `channels` x 16 x `frames`, channel 1 (if any) offset and scaled.
    fn cache_of(n: usize, channels: usize, frames: usize) -> FeatureCache {
        let per = channels * 16 * frames;
        let mut rng = ChaCha8Rng::seed_from_u64(3 + channels as u64);
        let features: Vec<f32> = (0..n * per)
            .map(|k| {
                let channel = (k % per) / (16 * frames);
                let x: f32 = rand::RngExt::random_range(&mut rng, -1.0..1.0);
                if channel == 1 { 10.0 + 4.0 * x } else { x }
            })
            .collect();
        let moments = features
            .chunks(per)
            .map(|c| clip_moments(c, channels))
            .collect();
        FeatureCache {
            preset: crate::features::Preset::paper(),
            shape: [n, channels, 16, frames],
            episodes: (0..n).collect(),
            features,
            moments,
        }
    }

    /// The `all` variant's pool: a one-microphone task's clips count on both channels, whole
    /// clips of two lengths do not batch, crops of them do, and one box per batch needs one
    /// length.
    #[test]
    fn a_pool_of_one_and_two_microphone_tasks_widens_and_crops_to_one_shape() {
        let (mono, stereo) = (cache_of(3, 1, 125), cache_of(4, 2, 113));
        let pool = Pool::new(vec![&mono, &stereo]).unwrap();
        assert_eq!(
            (pool.len(), pool.channels(), pool.min_frames()),
            (7, 2, 113)
        );
        assert_eq!(pool.shape(0), [2, 16, 125]);
        assert_eq!(pool.source(3), (1, 0));
        let stats = pool.stats();
        let mono_only = mono.stats(None);
        let n_mono = 3 * 16 * 125;
        let n_stereo = 4 * 16 * 113;
        assert_eq!(stats.count, (n_mono + n_stereo) as u64);
        // Channel 1: the mono clips (mean about 0) and the stereo's channel 1 (about 10).
        let stereo_1 = stereo.stats(None).mean[1];
        let want = (mono_only.mean[0] * n_mono as f64 + stereo_1 * n_stereo as f64)
            / (n_mono + n_stereo) as f64;
        assert!(
            (stats.mean[1] - want).abs() < 1e-9,
            "{} {want}",
            stats.mean[1]
        );
        let device = Device::flex();
        let samples = [(0, 0), (4, 4)];
        let config = |crop, boxes| ViewConfig {
            stats: &stats,
            crop,
            boxes,
            seed: 1,
            epoch: 0,
        };
        assert!(matches!(
            batch(&pool, &samples, &config(None, Boxes::PerSample), &device),
            Err(PoolError::Shapes { .. })
        ));
        let crop = CropConfig::reference(16, pool.min_frames());
        let (a, _) = batch(
            &pool,
            &samples,
            &config(Some(&crop), Boxes::PerSample),
            &device,
        )
        .unwrap();
        assert_eq!(a.dims(), [2, 2, 4, 14]);
        assert!(matches!(
            batch(
                &pool,
                &samples,
                &config(Some(&crop), Boxes::PerBatch),
                &device
            ),
            Err(PoolError::Shapes { .. })
        ));
        let other = cache_of(2, 1, 125);
        let mut other = other;
        other.shape[2] = 8;
        assert!(matches!(
            Pool::new(vec![&mono, &other]),
            Err(PoolError::Bands { index: 1, .. })
        ));
    }

    /// One box per batch: the same clip twice in a batch gives the same crop twice; per
    /// sample, two different crops.
    #[test]
    fn one_box_per_batch_crops_every_sample_alike() {
        let c = cache(2);
        let pool = Pool::with_clips(vec![&c], vec![(0, 0), (0, 0)]).unwrap();
        let stats = c.stats(None);
        let crop = CropConfig::same_size(16, 113);
        let device = Device::flex();
        let rows = |boxes, seed| {
            let config = ViewConfig {
                stats: &stats,
                crop: Some(&crop),
                boxes,
                seed,
                epoch: 1,
            };
            let (a, _) = batch(&pool, &[(0, 0), (1, 1)], &config, &device).unwrap();
            let v = a.into_data().try_to_vec::<f32>().unwrap();
            let half = v.len() / 2;
            (v[..half].to_vec(), v[half..].to_vec())
        };
        // Per sample, the two may both fall back to the central box (44 % of draws each):
        // over eight seeds some differ.
        let mut differ = 0;
        for seed in 0..8 {
            let (x, y) = rows(Boxes::PerBatch, seed);
            assert_eq!(x, y);
            let (x, y) = rows(Boxes::PerSample, seed);
            differ += usize::from(x != y);
        }
        assert!(differ > 0);
    }

    #[test]
    fn a_one_microphone_clip_feeds_a_two_channel_encoder_on_both_inputs() {
        let mono = [1.0, 2.0, 3.0];
        assert_eq!(
            widen(&mono, 1, 2).unwrap(),
            vec![1.0, 2.0, 3.0, 1.0, 2.0, 3.0]
        );
        let stereo = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(widen(&stereo, 2, 2).unwrap(), stereo.to_vec());
        assert_eq!(
            widen(&stereo, 2, 1).unwrap_err(),
            WidenError { from: 2, to: 1 }
        );
        assert!(widen(&[1.0, 2.0, 3.0], 2, 2).is_err());
    }

    #[test]
    fn act_pairs_two_recordings_of_one_action_and_aurl_one_recording() {
        let actions = [0, 0, 1, 1, 1, 2, 2];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (a, b) in pairs(&actions, Variant::Act, &mut rng).unwrap() {
            assert_ne!(a, b);
            assert_eq!(actions[a], actions[b]);
        }
        assert_eq!(
            pairs(&actions, Variant::Aurl, &mut rng).unwrap(),
            (0..7).map(|i| (i, i)).collect::<Vec<_>>()
        );
        assert_eq!(
            pairs(&[0, 1, 1], Variant::Aa, &mut rng).unwrap_err(),
            ViewError::SingleRecording {
                variant: Variant::Aa,
                action: 0
            }
        );
    }

    #[test]
    fn batches_are_normalised_cropped_to_shape_and_the_same_for_the_same_seed() {
        let c = cache(6);
        let stats = c.stats(None);
        let device = Device::flex();
        let samples: Vec<(usize, usize)> = (0..6).map(|i| (i, i)).collect();
        // Whole and normalised: each channel has mean 0 and deviation 1 over the cache.
        let pool = Pool::new(vec![&c]).unwrap();
        let views = |crop, seed, epoch| ViewConfig {
            stats: &stats,
            crop,
            boxes: Boxes::PerSample,
            seed,
            epoch,
        };
        let (whole, _) = batch(&pool, &samples, &views(None, 0, 0), &device).unwrap();
        assert_eq!(whole.dims(), [6, 2, 16, 113]);
        for ch in 0..2 {
            let x = whole.clone().narrow(1, ch, 1);
            let mean = x.clone().mean().into_data().try_to_vec::<f32>().unwrap()[0];
            let var = x.var(0).mean().into_data().try_to_vec::<f32>().unwrap()[0];
            assert!(mean.abs() < 1e-3, "channel {ch}: mean {mean}");
            assert!((var - 1.0).abs() < 0.05, "channel {ch}: variance {var}");
        }
        // Cropped as the reference code does; the two views differ, a seed repeats them.
        let crop = CropConfig::reference(16, 113);
        let (a, b) = batch(&pool, &samples, &views(Some(&crop), 5, 2), &device).unwrap();
        assert_eq!(a.dims(), [6, 2, 4, 14]);
        let (a2, _) = batch(&pool, &samples, &views(Some(&crop), 5, 2), &device).unwrap();
        let v = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(v(a.clone()), v(a2));
        assert_ne!(v(a.clone()), v(b));
        let (a3, _) = batch(&pool, &samples, &views(Some(&crop), 5, 3), &device).unwrap();
        assert_ne!(v(a), v(a3), "another epoch, other crops");
    }
}
