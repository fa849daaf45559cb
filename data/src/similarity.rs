//! The paper's audio-similarity metric, defined once: both clips resampled to 11 kHz and
//! zero-padded to equal length; per microphone the amplitude envelope (the signed maximum over
//! windows of the task's frame and hop); the DTW distance between the envelopes (the square root
//! of the summed squared differences along the optimal warping path, no band); averaged over
//! microphones (the paper's metric). Lower is more similar. The normalised form divides the
//! distance's offset from the mean distance between repeats of one action by their spread.

use crate::features::{ResampleError, resample};
use aurl_gym::{Audio, TaskSpec};
use thiserror::Error;

/// The rate both clips are compared at, Hz (the paper's).
pub const METRIC_RATE: u32 = 11_000;

#[derive(Debug, Error)]
pub enum SimilarityError {
    #[error("the clips have {0} and {1} channels; the metric compares microphone by microphone")]
    Channels(usize, usize),
    #[error("a clip has no channels")]
    Empty,
    #[error(transparent)]
    Resample(#[from] ResampleError),
    #[error(
        "{pairs} pairs of repeats: the normalisation needs at least two recordings of one action, and repeats that differ"
    )]
    NoSpread { pairs: usize },
}

/// The distances between recordings of the same action: what one more repeat scores, the
/// scale [`normalised`] measures in.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RepeatStats {
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    pub pairs: usize,
}

impl RepeatStats {
    /// The statistics of every pair of recordings within each group (one group per action).
    pub fn of(groups: &[Vec<&Audio>], spec: &TaskSpec) -> Result<Self, SimilarityError> {
        let mut distances = Vec::new();
        for group in groups {
            for (r, a) in group.iter().enumerate() {
                for b in &group[r + 1..] {
                    distances.push(audio_distance(a, b, spec)?);
                }
            }
        }
        Self::from_distances(&distances)
    }

    pub fn from_distances(distances: &[f64]) -> Result<Self, SimilarityError> {
        let pairs = distances.len();
        let mean = distances.iter().sum::<f64>() / pairs as f64;
        let std = (distances.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / pairs as f64).sqrt();
        if pairs == 0 || std.is_nan() || std <= 0.0 || !mean.is_finite() {
            return Err(SimilarityError::NoSpread { pairs });
        }
        Ok(RepeatStats { mean, std, pairs })
    }

    /// `distance` on this scale: 0 is a typical repeat's distance, 1 one spread further.
    pub fn normalise(&self, distance: f64) -> f64 {
        normalised(distance, self.mean, self.std)
    }
}

/// The signed maximum of `signal` over windows of `frame` samples every `hop`, from the first
/// sample to the last (the last windows are shorter).
pub fn envelope(signal: &[f32], frame: usize, hop: usize) -> Vec<f32> {
    let (frame, hop) = (frame.max(1), hop.max(1));
    (0..signal.len())
        .step_by(hop)
        .map(|start| {
            signal[start..(start + frame).min(signal.len())]
                .iter()
                .fold(f32::NEG_INFINITY, |m, &v| m.max(v))
        })
        .collect()
}

/// Dynamic time warping distance: the square root of the smallest sum of squared differences
/// along a warping path from (0, 0) to the end of both series (steps (1,0), (0,1), (1,1), no
/// window), as dtaidistance's `distance` computes it; NaN where a series holds a value that is
/// not finite (no recording does). Written
/// here because no well-kept Rust crate implements this variant.
///
/// The cost matrix is swept by anti-diagonals (cells with equal i + j) rather than by rows: a
/// row's cells each wait for their left neighbour, one add and one min after another, while a
/// diagonal's cells depend only on the two diagonals before it, so the sweep runs in vector
/// lanes. `multiversion` compiles it for AVX-512 and AVX2 too and picks the widest the CPU
/// has at run time. Each cell sums and compares exactly as a row sweep would, so the result
/// is the same to the bit.
pub fn dtw(a: &[f32], b: &[f32]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return if a.len() == b.len() {
            0.0
        } else {
            f64::INFINITY
        };
    }
    if a.iter().chain(b).any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    let a: Vec<f64> = a.iter().map(|&x| f64::from(x)).collect();
    // Reversed, so that the b-values along a diagonal are contiguous.
    let b_reversed: Vec<f64> = b.iter().rev().map(|&y| f64::from(y)).collect();
    anti_diagonal_sweep(&a, &b_reversed).sqrt()
}

/// The smallest summed squared difference, D(n, m), by anti-diagonals `k = i + j` of the
/// (n + 1) x (m + 1) matrix whose row and column 0 are the boundary (D(0, 0) = 0, infinite
/// elsewhere). Each diagonal is stored by its row index i, with the cells just outside its
/// range set to infinity so that the next two diagonals read the boundary there.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn anti_diagonal_sweep(a: &[f64], b_reversed: &[f64]) -> f64 {
    let (n, m) = (a.len(), b_reversed.len());
    let mut before_last = vec![f64::INFINITY; n + 2];
    let mut last = vec![f64::INFINITY; n + 2];
    let mut current = vec![f64::INFINITY; n + 2];
    before_last[0] = 0.0;
    for k in 2..=n + m {
        let lo = (k.saturating_sub(m)).max(1);
        let hi = n.min(k - 1);
        current[lo - 1] = f64::INFINITY;
        current[hi + 1] = f64::INFINITY;
        // Cell (i, k - i) compares a[i - 1] with b[k - i - 1] = b_reversed[m - k + i].
        let xs = &a[lo - 1..hi];
        let ys = &b_reversed[m + lo - k..m + hi + 1 - k];
        let diagonal = &before_last[lo - 1..hi];
        let up = &last[lo - 1..hi];
        let left = &last[lo..=hi];
        for ((((out, &x), &y), (&d, &u)), &l) in current[lo..=hi]
            .iter_mut()
            .zip(xs)
            .zip(ys)
            .zip(diagonal.iter().zip(up))
            .zip(left)
        {
            // Compare-and-select (not f64::min, whose NaN rule does not vectorise as well):
            // no NaN reaches here.
            let best = if d < u { d } else { u };
            let best = if best < l { best } else { l };
            *out = (x - y) * (x - y) + best;
        }
        std::mem::swap(&mut before_last, &mut last);
        std::mem::swap(&mut last, &mut current);
    }
    last[n]
}

/// The paper's raw audio distance between two recordings of a task.
pub fn audio_distance(a: &Audio, b: &Audio, spec: &TaskSpec) -> Result<f64, SimilarityError> {
    if a.channels.len() != b.channels.len() {
        return Err(SimilarityError::Channels(
            a.channels.len(),
            b.channels.len(),
        ));
    }
    if a.channels.is_empty() {
        return Err(SimilarityError::Empty);
    }
    let mut ra = resample(&a.channels, a.sample_rate, METRIC_RATE)?;
    let mut rb = resample(&b.channels, b.sample_rate, METRIC_RATE)?;
    let len = ra[0].len().max(rb[0].len());
    for c in ra.iter_mut().chain(rb.iter_mut()) {
        c.resize(len, 0.0);
    }
    let total: f64 = ra
        .iter()
        .zip(&rb)
        .map(|(x, y)| {
            dtw(
                &envelope(x, spec.envelope_frame, spec.envelope_hop),
                &envelope(y, spec.envelope_frame, spec.envelope_hop),
            )
        })
        .sum();
    Ok(total / ra.len() as f64)
}

/// The paper's normalised distance, (x - mu) / sigma, with mu and sigma the mean and standard
/// deviation of the raw distances between recordings of the same action.
pub fn normalised(distance: f64, repeat_mean: f64, repeat_std: f64) -> f64 {
    (distance - repeat_mean) / repeat_std
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::collection::vec;
    use proptest::prelude::*;

    /// The textbook sweep, row by row with two rows kept: what the anti-diagonal sweep must
    /// equal to the bit.
    fn dtw_by_rows(a: &[f32], b: &[f32]) -> f64 {
        let mut previous = vec![f64::INFINITY; b.len() + 1];
        let mut current = vec![f64::INFINITY; b.len() + 1];
        previous[0] = 0.0;
        for &x in a {
            current[0] = f64::INFINITY;
            for (j, &y) in b.iter().enumerate() {
                let d = (f64::from(x) - f64::from(y)).powi(2);
                current[j + 1] = d + previous[j].min(previous[j + 1]).min(current[j]);
            }
            std::mem::swap(&mut previous, &mut current);
        }
        previous[b.len()].sqrt()
    }

    proptest! {
        #[test]
        fn the_diagonal_sweep_equals_the_row_sweep_to_the_bit(
            a in vec(-2.0f32..2.0, 1..90),
            b in vec(-2.0f32..2.0, 1..90),
        ) {
            prop_assert_eq!(dtw(&a, &b).to_bits(), dtw_by_rows(&a, &b).to_bits());
        }
    }

    #[test]
    fn a_value_that_is_not_finite_gives_nan() {
        assert!(dtw(&[0.0, f32::NAN, 1.0], &[0.0, 1.0]).is_nan());
        assert!(dtw(&[0.0, 1.0], &[f32::INFINITY, 0.0]).is_nan());
        assert!(dtw(&[0.0, 1.0], &[f32::NAN]).is_nan());
        assert_eq!(dtw(&[], &[]), 0.0);
        assert_eq!(dtw(&[1.0], &[]), f64::INFINITY);
    }

    #[test]
    fn dtw_matches_hand_computed_paths() {
        // a = [0, 1, 2], b = [0, 2]: best path (0,0) (1,0)|(1,1) (2,1): 0 + 1 + 0 = 1.
        assert!((dtw(&[0.0, 1.0, 2.0], &[0.0, 2.0]) - 1.0).abs() < 1e-12);
        // Equal series, and a series against a time-stretched copy of itself: 0.
        assert_eq!(dtw(&[1.0, 3.0, 2.0], &[1.0, 3.0, 2.0]), 0.0);
        assert_eq!(dtw(&[1.0, 3.0, 2.0], &[1.0, 1.0, 3.0, 3.0, 2.0]), 0.0);
        // [1, 2] vs [3]: both points meet 3: sqrt(4 + 1).
        assert!((dtw(&[1.0, 2.0], &[3.0]) - 5f64.sqrt()).abs() < 1e-12);
        // Symmetric; never more than the Euclidean distance of equal-length series.
        let (x, y) = ([0.0, 2.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 0.0, 1.0]);
        assert_eq!(dtw(&x, &y), dtw(&y, &x));
        let euclid = x
            .iter()
            .zip(&y)
            .map(|(p, q)| f64::from(p - q).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(dtw(&x, &y) < euclid);
    }

    #[test]
    fn repeat_statistics_are_the_mean_and_population_spread_of_the_pairs() {
        let stats = RepeatStats::from_distances(&[1.0, 2.0, 3.0, 6.0]).unwrap();
        assert_eq!(stats.mean, 3.0);
        assert!((stats.std - 3.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(stats.normalise(3.0), 0.0);
        assert!((stats.normalise(3.0 + stats.std) - 1.0).abs() < 1e-12);
        assert!(matches!(
            RepeatStats::from_distances(&[]),
            Err(SimilarityError::NoSpread { pairs: 0 })
        ));
        assert!(matches!(
            RepeatStats::from_distances(&[2.0, 2.0]),
            Err(SimilarityError::NoSpread { pairs: 2 })
        ));
    }

    #[test]
    fn envelope_takes_the_signed_maximum_of_each_window() {
        let s = [0.1, -0.5, 0.3, -0.2, -0.4, -0.6, 0.0];
        assert_eq!(envelope(&s, 2, 2), vec![0.1, 0.3, -0.4, 0.0]);
        assert_eq!(envelope(&s, 4, 2), vec![0.3, 0.3, 0.0, 0.0]);
    }

    #[test]
    fn the_distance_is_zero_for_equal_clips_and_grows_with_difference() {
        let spec = aurl_gym::TaskId::Swatting.spec();
        let clip = |delay: usize, gain: f32| {
            let mut c = vec![0.0f32; 44100];
            for (k, v) in c[delay..delay + 2000].iter_mut().enumerate() {
                *v = gain * (-(k as f32) / 300.0).exp() * ((k as f32) * 0.3).sin();
            }
            Audio {
                sample_rate: 44100,
                channel_names: vec!["a".into(), "b".into()],
                channels: vec![c.clone(), c],
            }
        };
        let a = clip(5000, 0.5);
        assert!(audio_distance(&a, &a, &spec).unwrap() < 1e-6);
        let near = audio_distance(&a, &clip(5000, 0.4), &spec).unwrap();
        let far = audio_distance(&a, &clip(5000, 0.1), &spec).unwrap();
        assert!(0.0 < near && near < far, "{near} {far}");
        let one = Audio {
            channels: vec![a.channels[0].clone()],
            channel_names: vec!["a".into()],
            ..a.clone()
        };
        assert!(matches!(
            audio_distance(&a, &one, &spec),
            Err(SimilarityError::Channels(2, 1))
        ));
    }
}
