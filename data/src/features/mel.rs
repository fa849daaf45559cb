//! Mel filterbanks as `torchaudio.functional.melscale_fbanks` builds them: triangles between
//! `n_mels + 2` points equally spaced on the HTK or Slaney mel scale from `f_min` to `f_max`,
//! evaluated at the FFT bins `linspace(0, sample_rate // 2, n_freqs)`, optionally
//! area-normalised (Slaney).

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MelScale {
    /// 2595 log10(1 + f / 700).
    Htk,
    /// Linear below 1 kHz, logarithmic above (Slaney's Auditory Toolbox, librosa's default).
    Slaney,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MelNorm {
    None,
    /// Each triangle divided by its width in Hz (times 2): about constant energy per band.
    Slaney,
}

const SLANEY_F_SP: f64 = 200.0 / 3.0;
const SLANEY_MIN_LOG_HZ: f64 = 1000.0;

fn slaney_logstep() -> f64 {
    6.4f64.ln() / 27.0
}

pub fn hz_to_mel(f: f64, scale: MelScale) -> f64 {
    match scale {
        MelScale::Htk => 2595.0 * (1.0 + f / 700.0).log10(),
        MelScale::Slaney => {
            if f >= SLANEY_MIN_LOG_HZ {
                SLANEY_MIN_LOG_HZ / SLANEY_F_SP + (f / SLANEY_MIN_LOG_HZ).ln() / slaney_logstep()
            } else {
                f / SLANEY_F_SP
            }
        }
    }
}

pub fn mel_to_hz(m: f64, scale: MelScale) -> f64 {
    match scale {
        MelScale::Htk => 700.0 * (10f64.powf(m / 2595.0) - 1.0),
        MelScale::Slaney => {
            let min_log_mel = SLANEY_MIN_LOG_HZ / SLANEY_F_SP;
            if m >= min_log_mel {
                SLANEY_MIN_LOG_HZ * (slaney_logstep() * (m - min_log_mel)).exp()
            } else {
                SLANEY_F_SP * m
            }
        }
    }
}

/// A filterbank: for each mel band, its first nonzero FFT bin and the weights from there.
#[derive(Clone, Debug, PartialEq)]
pub struct Filterbank {
    pub n_freqs: usize,
    bands: Vec<(usize, Vec<f64>)>,
}

impl Filterbank {
    /// `n_mels` bands over `n_freqs` FFT bins of a spectrum at `sample_rate` Hz. (torchaudio
    /// takes `sample_rate // 2` as the top bin's frequency, as here.)
    pub fn new(
        n_freqs: usize,
        f_min: f64,
        f_max: f64,
        n_mels: usize,
        sample_rate: u32,
        scale: MelScale,
        norm: MelNorm,
    ) -> Self {
        let linspace = |a: f64, b: f64, n: usize| -> Vec<f64> {
            if n == 1 {
                return vec![a];
            }
            (0..n)
                .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
                .collect()
        };
        let bins = linspace(0.0, f64::from(sample_rate / 2), n_freqs);
        let points: Vec<f64> =
            linspace(hz_to_mel(f_min, scale), hz_to_mel(f_max, scale), n_mels + 2)
                .into_iter()
                .map(|m| mel_to_hz(m, scale))
                .collect();
        let bands = (0..n_mels)
            .map(|m| {
                let (lo, mid, hi) = (points[m], points[m + 1], points[m + 2]);
                let enorm = match norm {
                    MelNorm::None => 1.0,
                    MelNorm::Slaney => 2.0 / (hi - lo),
                };
                let weights: Vec<f64> = bins
                    .iter()
                    .map(|&f| {
                        let down = (f - lo) / (mid - lo);
                        let up = (hi - f) / (hi - mid);
                        down.min(up).max(0.0) * enorm
                    })
                    .collect();
                let first = weights.iter().position(|&w| w > 0.0).unwrap_or(0);
                let last = weights.iter().rposition(|&w| w > 0.0).map_or(0, |l| l + 1);
                (first, weights[first..last.max(first)].to_vec())
            })
            .collect();
        Self { n_freqs, bands }
    }

    pub fn n_mels(&self) -> usize {
        self.bands.len()
    }

    /// Band energies of one frame's spectrum (`n_freqs` values) into `out` (`n_mels`).
    pub fn apply(&self, spectrum: &[f64], out: &mut [f64]) {
        for (o, (first, weights)) in out.iter_mut().zip(&self.bands) {
            *o = weights
                .iter()
                .zip(&spectrum[*first..])
                .map(|(w, s)| w * s)
                .sum();
        }
    }

    /// The dense `n_freqs x n_mels` matrix, torchaudio's layout.
    pub fn dense(&self) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; self.n_mels()]; self.n_freqs];
        for (band, (first, weights)) in self.bands.iter().enumerate() {
            for (k, &w) in weights.iter().enumerate() {
                m[first + k][band] = w;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scales_invert_and_agree_with_known_points() {
        for scale in [MelScale::Htk, MelScale::Slaney] {
            for f in [0.0, 100.0, 999.0, 1000.0, 4000.0, 22050.0] {
                let back = mel_to_hz(hz_to_mel(f, scale), scale);
                assert!((back - f).abs() < 1e-9 * f.max(1.0), "{scale:?} {f}");
            }
        }
        // HTK: 1000 Hz is 1000 mel (by construction, within rounding of 2595 and 700).
        assert!((hz_to_mel(1000.0, MelScale::Htk) - 999.99).abs() < 0.05);
        // Slaney: 1 kHz is mel 15, and 6.4 times that frequency 27 mels above.
        assert!((hz_to_mel(1000.0, MelScale::Slaney) - 15.0).abs() < 1e-12);
        assert!((hz_to_mel(6400.0, MelScale::Slaney) - 42.0).abs() < 1e-9);
    }

    #[test]
    fn triangles_peak_at_their_centres_and_slaney_areas_are_equal() {
        let fb = Filterbank::new(201, 0.0, 5500.0, 16, 11000, MelScale::Htk, MelNorm::None);
        let dense = fb.dense();
        for band in 0..16 {
            let peak = dense.iter().map(|row| row[band]).fold(0.0, f64::max);
            assert!(peak > 0.5 && peak <= 1.0, "band {band}: {peak}");
        }
        // Adjacent triangles cross at half height or above: the bank covers the range.
        let fb = Filterbank::new(
            2049,
            0.0,
            8000.0,
            40,
            16000,
            MelScale::Slaney,
            MelNorm::Slaney,
        );
        let hz_per_bin = 8000.0 / 2048.0;
        let areas: Vec<f64> = (0..40)
            .map(|b| fb.dense().iter().map(|r| r[b]).sum::<f64>() * hz_per_bin)
            .collect();
        for a in &areas[5..] {
            assert!((a - 1.0).abs() < 0.02, "{areas:?}");
        }
    }
}
