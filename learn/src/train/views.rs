//! The two views of each BYOL sample, by the paper's variants, and the batches they make:
//!
//! - `aurl`: one recording, cropped twice;
//! - `act`: two different recordings of the same action, whole;
//! - `aa`: two recordings of the same action, each cropped.
//!
//! (`all`, pretraining on every task's recordings together, is a choice of dataset, not of
//! views; its one- and two-microphone tasks share one two-channel encoder through [`widen`].)
//! Features are normalised per channel by the statistics given (the pretraining set's),
//! then cropped. Every sample's crops draw from a generator seeded by the run's seed, the epoch,
//! the sample and the view, so that a batch is the same whichever thread builds it and after a
//! resume.

use super::crop::{CropConfig, random_resized_crop};
use crate::features::{ChannelStats, FeatureCache};
use burn::tensor::{Device, Tensor, TensorData};
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use thiserror::Error;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    Aurl,
    Act,
    Aa,
}

impl Variant {
    pub fn crops(self) -> bool {
        matches!(self, Variant::Aurl | Variant::Aa)
    }

    /// Whether its two views are two recordings of one action.
    pub fn pairs_recordings(self) -> bool {
        matches!(self, Variant::Act | Variant::Aa)
    }
}

impl std::str::FromStr for Variant {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "aurl" => Ok(Variant::Aurl),
            "act" => Ok(Variant::Act),
            "aa" => Ok(Variant::Aa),
            other => Err(format!("{other:?} is none of aurl, act, aa")),
        }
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

/// One clip normalised per channel.
fn normalised(clip: &[f32], channels: usize, stats: &ChannelStats) -> Vec<f32> {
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

/// The batch of `samples` (pairs by cache index) as two tensors (batch, channels, bands,
/// frames), normalised by `stats` and, with `crop`, cropped per sample and view.
pub fn batch(
    cache: &FeatureCache,
    samples: &[(usize, usize)],
    stats: &ChannelStats,
    crop: Option<&CropConfig>,
    seed: u64,
    epoch: usize,
    device: &Device,
) -> (Tensor<4>, Tensor<4>) {
    let [_, channels, bands, frames] = cache.shape;
    let out = crop.map_or([bands, frames], |c| c.output);
    let view = |which: u8| {
        let mut data = Vec::with_capacity(samples.len() * channels * out[0] * out[1]);
        for &(a, b) in samples {
            let clip = normalised(cache.clip(if which == 0 { a } else { b }), channels, stats);
            match crop {
                Some(c) => {
                    // Seeded by the sample (its first clip) and the view.
                    let mut rng = view_rng(seed, epoch, a, which);
                    data.extend(random_resized_crop(
                        &clip,
                        [channels, bands, frames],
                        c,
                        &mut rng,
                    ));
                }
                None => data.extend(clip),
            }
        }
        Tensor::<4>::from_data(
            TensorData::new(data, [samples.len(), channels, out[0], out[1]]),
            device,
        )
    };
    (view(0), view(1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::stats::clip_moments;

    /// A cache of `n` two-channel 16 x 113 clips, channel 1 offset and scaled.
    fn cache(n: usize) -> FeatureCache {
        let per = 2 * 16 * 113;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let features: Vec<f32> = (0..n * per)
            .map(|k| {
                let channel = (k % per) / (16 * 113);
                let x: f32 = rand::RngExt::random_range(&mut rng, -1.0..1.0);
                if channel == 1 { 10.0 + 4.0 * x } else { x }
            })
            .collect();
        let moments = features.chunks(per).map(|c| clip_moments(c, 2)).collect();
        FeatureCache {
            preset: crate::features::Preset::paper(),
            shape: [n, 2, 16, 113],
            episodes: (0..n).collect(),
            features,
            moments,
        }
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
        let (whole, _) = batch(&c, &samples, &stats, None, 0, 0, &device);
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
        let (a, b) = batch(&c, &samples, &stats, Some(&crop), 5, 2, &device);
        assert_eq!(a.dims(), [6, 2, 4, 14]);
        let (a2, _) = batch(&c, &samples, &stats, Some(&crop), 5, 2, &device);
        let v = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(v(a.clone()), v(a2));
        assert_ne!(v(a.clone()), v(b));
        let (a3, _) = batch(&c, &samples, &stats, Some(&crop), 5, 3, &device);
        assert_ne!(v(a), v(a3), "another epoch, other crops");
    }
}
