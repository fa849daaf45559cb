//! The short-time power spectrum as `torchaudio.transforms.Spectrogram` computes it (which
//! calls `torch.stft`): a periodic Hann window of `win_length` centred in `n_fft`, frames every
//! `hop` samples of the signal reflect-padded by `n_fft / 2` at both ends (`center=True`), the
//! one-sided FFT (realfft), optionally normalised, raised to `power`. Computed in f64, so that
//! the result is at least as exact as PyTorch's f32.

use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// How the spectrum is scaled (torchaudio's `normalized`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalization {
    /// None (`normalized=False`).
    None,
    /// Divided by the window's L2 norm (`normalized=True` or `"window"`).
    Window,
    /// Divided by sqrt(n_fft) (`"frame_length"`).
    FrameLength,
}

/// The STFT's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StftConfig {
    pub n_fft: usize,
    pub win_length: usize,
    pub hop: usize,
    /// Reflect-pad by `n_fft / 2` at both ends so that frame `t` is centred on sample
    /// `t * hop`.
    pub center: bool,
    pub normalization: Normalization,
    /// Exponent of the magnitude: 2 for power, 1 for magnitude.
    pub power: f64,
}

/// A planned STFT: the window and the FFT, shared by every call (and thread).
pub struct Stft {
    config: StftConfig,
    /// The window, zero-padded to `n_fft` and already scaled by the normalisation (so that
    /// `|FFT(x * window)|^p` is the result).
    window: Vec<f64>,
    fft: Arc<dyn RealToComplex<f64>>,
}

impl Stft {
    /// Panics on an impossible configuration (zero sizes, a window longer than the FFT), which
    /// presets never have.
    pub fn new(config: StftConfig) -> Self {
        assert!(
            config.n_fft > 0 && config.hop > 0,
            "n_fft and hop must be positive"
        );
        assert!(
            (1..=config.n_fft).contains(&config.win_length),
            "win_length must be in 1..=n_fft"
        );
        let left = (config.n_fft - config.win_length) / 2;
        let mut window = vec![0.0; config.n_fft];
        for n in 0..config.win_length {
            // Periodic Hann (torch.hann_window's default).
            let phase = std::f64::consts::TAU * n as f64 / config.win_length as f64;
            window[left + n] = 0.5 - 0.5 * phase.cos();
        }
        let scale = match config.normalization {
            Normalization::None => 1.0,
            Normalization::Window => 1.0 / window.iter().map(|w| w * w).sum::<f64>().sqrt(),
            Normalization::FrameLength => 1.0 / (config.n_fft as f64).sqrt(),
        };
        for w in &mut window {
            *w *= scale;
        }
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(config.n_fft);
        Self {
            config,
            window,
            fft,
        }
    }

    pub fn config(&self) -> &StftConfig {
        &self.config
    }

    /// Frequency bins: `n_fft / 2 + 1`.
    pub fn bins(&self) -> usize {
        self.config.n_fft / 2 + 1
    }

    /// Frames for a signal of `len` samples (0 if it is too short to frame).
    pub fn frames(&self, len: usize) -> usize {
        let padded = if self.config.center {
            len + 2 * (self.config.n_fft / 2)
        } else {
            len
        };
        if padded < self.config.n_fft {
            0
        } else {
            1 + (padded - self.config.n_fft) / self.config.hop
        }
    }

    /// Whether reflect padding is possible: it needs more samples than the padding.
    pub fn accepts(&self, len: usize) -> bool {
        self.frames(len) > 0 && (!self.config.center || len > self.config.n_fft / 2)
    }

    /// The spectrum of `signal`, calling `each(t, bins)` for every frame `t` in order with the
    /// frame's `n_fft / 2 + 1` values. Panics if `!self.accepts(signal.len())`.
    pub fn for_each_frame(&self, signal: &[f32], mut each: impl FnMut(usize, &[f64])) {
        assert!(
            self.accepts(signal.len()),
            "a signal of {} samples is too short for an STFT of {}",
            signal.len(),
            self.config.n_fft
        );
        let n_fft = self.config.n_fft;
        let pad = if self.config.center { n_fft / 2 } else { 0 };
        let len = signal.len() as isize;
        // Reflect without repeating the edge, as torch's "reflect" mode.
        let at = |i: isize| -> f64 {
            let j = if i < 0 {
                -i
            } else if i >= len {
                2 * (len - 1) - i
            } else {
                i
            };
            f64::from(signal[j as usize])
        };
        let mut frame = self.fft.make_input_vec();
        let mut spectrum = self.fft.make_output_vec();
        let mut scratch = self.fft.make_scratch_vec();
        let mut values = vec![0.0; self.bins()];
        let power = self.config.power;
        for t in 0..self.frames(signal.len()) {
            let start = (t * self.config.hop) as isize - pad as isize;
            if start >= 0 && start + n_fft as isize <= len {
                let s = &signal[start as usize..start as usize + n_fft];
                for ((f, &x), &w) in frame.iter_mut().zip(s).zip(&self.window) {
                    *f = f64::from(x) * w;
                }
            } else {
                for (k, (f, &w)) in frame.iter_mut().zip(&self.window).enumerate() {
                    *f = at(start + k as isize) * w;
                }
            }
            self.fft
                .process_with_scratch(&mut frame, &mut spectrum, &mut scratch)
                .expect("buffers are the planned sizes");
            for (v, c) in values.iter_mut().zip(&spectrum) {
                *v = magnitude_power(*c, power);
            }
            each(t, &values);
        }
    }
}

fn magnitude_power(c: Complex<f64>, power: f64) -> f64 {
    let squared = c.norm_sqr();
    if power == 2.0 {
        squared
    } else if power == 1.0 {
        squared.sqrt()
    } else {
        squared.powf(power / 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(normalization: Normalization) -> StftConfig {
        StftConfig {
            n_fft: 16,
            win_length: 16,
            hop: 4,
            center: true,
            normalization,
            power: 2.0,
        }
    }

    /// The spectrum by the definition, one frame, for comparison.
    fn direct(signal: &[f64], start: isize, window: &[f64]) -> Vec<f64> {
        let n = window.len();
        let len = signal.len() as isize;
        let x = |i: isize| {
            let j = if i < 0 {
                -i
            } else if i >= len {
                2 * (len - 1) - i
            } else {
                i
            };
            signal[j as usize]
        };
        (0..=n / 2)
            .map(|k| {
                let (mut re, mut im) = (0.0, 0.0);
                for (m, w) in window.iter().enumerate() {
                    let v = x(start + m as isize) * w;
                    let phase = -std::f64::consts::TAU * (k * m) as f64 / n as f64;
                    re += v * phase.cos();
                    im += v * phase.sin();
                }
                re * re + im * im
            })
            .collect()
    }

    #[test]
    fn frames_follow_torch_stft_and_match_the_definition() {
        let stft = Stft::new(config(Normalization::None));
        assert_eq!(stft.frames(100), 1 + 100 / 4);
        let signal: Vec<f32> = (0..37).map(|i| ((i * 7 % 11) as f32 - 5.0) / 5.0).collect();
        let wide: Vec<f64> = signal.iter().map(|&v| f64::from(v)).collect();
        let hann: Vec<f64> = (0..16)
            .map(|n| 0.5 - 0.5 * (std::f64::consts::TAU * n as f64 / 16.0).cos())
            .collect();
        let mut count = 0;
        stft.for_each_frame(&signal, |t, values| {
            let want = direct(&wide, t as isize * 4 - 8, &hann);
            for (a, b) in values.iter().zip(&want) {
                assert!((a - b).abs() <= 1e-9 * b.max(1.0), "frame {t}: {a} vs {b}");
            }
            count += 1;
        });
        assert_eq!(count, stft.frames(37));
    }

    #[test]
    fn window_normalisation_makes_a_full_scale_tone_independent_of_the_window() {
        // A bin-centred tone of amplitude 1: its bin holds (sum w / 2)^2 unnormalised and
        // (sum w)^2 / (4 sum w^2) with the window norm.
        let tone: Vec<f32> = (0..160)
            .map(|i| (std::f64::consts::TAU * 2.0 * i as f64 / 16.0).cos() as f32)
            .collect();
        for (normalization, want) in [
            (Normalization::None, 16.0),
            (Normalization::Window, 64.0 / (4.0 * 6.0)),
            (Normalization::FrameLength, 16.0 / 16.0),
        ] {
            let stft = Stft::new(config(normalization));
            let mut middle = 0.0;
            stft.for_each_frame(&tone, |t, v| {
                if t == 20 {
                    middle = v[2];
                }
            });
            // (The tone is rounded to f32.)
            assert!(
                (middle - want).abs() < 1e-6 * want,
                "{normalization:?}: {middle}"
            );
        }
    }

    #[test]
    fn too_short_signals_are_not_accepted() {
        let stft = Stft::new(config(Normalization::None));
        assert!(!stft.accepts(8));
        assert!(stft.accepts(9));
    }
}
