//! Per-channel mean and standard deviation of features, over episodes, mel bands and frames
//! (as the authors' code computes them), accumulated in one streaming pass: each clip's moments (count, mean, sum of
//! squared deviations) are computed exactly from the clip, and clips are combined with Chan et
//! al.'s pairwise update, in f64. Any subset's statistics (all episodes for pretraining, the
//! train split for the probe) come from merging its clips' moments.
//!
//! The standard deviation is the population one (over all values, no Bessel correction); the
//! reference code's `StatsRecorder` merged unbiased per-batch deviations by batch weight,
//! which this does not reproduce.

use serde::{Deserialize, Serialize};

/// Count, mean and sum of squared deviations of a set of values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    pub count: u64,
    pub mean: f64,
    pub m2: f64,
}

impl Moments {
    /// Two passes over `values`: the mean, then the squared deviations from it.
    pub fn of(values: &[f32]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let n = values.len() as f64;
        let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let m2 = values.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum();
        Self {
            count: values.len() as u64,
            mean,
            m2,
        }
    }

    /// The moments of the union of two disjoint sets.
    pub fn merge(self, other: Self) -> Self {
        if self.count == 0 {
            return other;
        }
        if other.count == 0 {
            return self;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let delta = other.mean - self.mean;
        Self {
            count: self.count + other.count,
            mean: self.mean + delta * nb / n,
            m2: self.m2 + other.m2 + delta * delta * na * nb / n,
        }
    }

    /// Population standard deviation.
    pub fn std(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.m2 / self.count as f64).sqrt()
        }
    }
}

/// Mean and standard deviation per channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelStats {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
    /// Values per channel they were computed from.
    pub count: u64,
}

/// One clip's moments per channel, from its features laid out `channels x rest`.
pub fn clip_moments(features: &[f32], channels: usize) -> Vec<Moments> {
    let per = features.len() / channels.max(1);
    features.chunks_exact(per.max(1)).map(Moments::of).collect()
}

/// The per-channel statistics of a set of clips, from each clip's per-channel moments.
pub fn channel_stats<'a>(
    moments: impl IntoIterator<Item = &'a [Moments]>,
    channels: usize,
) -> ChannelStats {
    let mut total = vec![Moments::default(); channels];
    for clip in moments {
        for (t, m) in total.iter_mut().zip(clip) {
            *t = t.merge(*m);
        }
    }
    ChannelStats {
        mean: total.iter().map(|m| m.mean).collect(),
        std: total.iter().map(Moments::std).collect(),
        count: total.first().map_or(0, |m| m.count),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streaming_statistics_equal_a_two_pass_computation() {
        // Clips of different scales and offsets, as spectrogram energies are.
        let clips: Vec<Vec<f32>> = (0..37)
            .map(|k| {
                (0..2 * 16 * 13)
                    .map(|i| {
                        let x = ((i * 7919 + k * 104_729) % 1000) as f32 / 1000.0;
                        1e3 * (k as f32 + 1.0) * x * x + if i < 208 { 5.0 } else { -2.0 }
                    })
                    .collect()
            })
            .collect();
        let moments: Vec<Vec<Moments>> = clips.iter().map(|c| clip_moments(c, 2)).collect();
        let stats = channel_stats(moments.iter().map(Vec::as_slice), 2);
        for c in 0..2 {
            let values: Vec<f64> = clips
                .iter()
                .flat_map(|clip| clip[c * 208..(c + 1) * 208].iter().map(|&v| f64::from(v)))
                .collect();
            let n = values.len() as f64;
            let mean = values.iter().sum::<f64>() / n;
            let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
            assert!((stats.mean[c] - mean).abs() <= 1e-12 * mean.abs(), "{c}");
            assert!((stats.std[c] - std).abs() <= 1e-12 * std, "{c}");
        }
        assert_eq!(stats.count, 37 * 208);
        // A subset is the merge of its clips only.
        let odd = channel_stats(moments.iter().skip(1).step_by(2).map(Vec::as_slice), 2);
        assert_eq!(odd.count, 18 * 208);
        assert!(odd.mean != stats.mean);
    }
}
