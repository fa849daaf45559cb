//! The modes of vibration heard in a clip, fitted by RealImpact's procedure (Clarke et al.,
//! CVPR 2023) so that a simulated and a recorded strike can be compared mode by mode: the
//! frequency in cents, the decay as a ratio.
//!
//! - **Frequencies.** The power spectrum of one microphone's signal from the first strike on
//!   ([`SEGMENT_S`]), averaged over Hann-windowed frames (Welch's method: RealImpact fits one
//!   impact per recording, a task's clip strikes several times); its peaks at least
//!   [`PEAK_DB`] above the spectrum's median (the noise floor; RealImpact's recordings are
//!   calibrated, ours are in full scale, so the threshold is relative), standing
//!   [`LOCAL_PROMINENCE_DB`] over their surroundings, and at least [`APART`] apart in frequency, loudest first, [`MAX_MODES`] at most. A peak's frequency is refined
//!   by a parabola through its bin's neighbours in dB.
//! - **Decays.** The signal band-passed [`BAND_HZ`] wide around the mode, its energy envelope
//!   in dB, and a least-squares line through it from where it has fallen to 90 % of its range
//!   (top to the band's noise, from the spectrum's median) to where it reaches 10 %, but no
//!   nearer the noise than 20 dB (closer, the noise bends the line: RealImpact's recordings
//!   are far quieter than a robot's), no sooner than 3 of the band's response times past the peak and no later than
//!   5 before the next strike: the first strike's ring. RealImpact band-passes with a Butterworth filter; here the band is a
//!   Gaussian of that full width at half maximum, applied to the spectrum, because a Gaussian
//!   neither rings nor leaks (a rectangular band's 1/t tails would sit 25 dB under the
//!   onset) and leaves an exponential decay's slope exact once the onset has passed. The
//!   envelope is the analytic signal's, computed from the band's bins alone by a short
//!   inverse FFT, so fitting a mode costs microseconds.
//!
//! What a 20 Hz band cannot see: a mode decaying faster than about pi x [`BAND_HZ`] per second
//! has fallen before the band's own 20 ms response has, so its fitted decay is the band's;
//! such fits are reported as unresolved ([`DECAY_LIMIT_PER_S`]). Two modes closer than the
//! band beat inside it, and the fit follows their beating.

use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use rustfft::FftPlanner;

use crate::features::{Normalization, Stft, StftConfig};

/// How much of the clip from its first strike the modes are fitted over, s.
pub const SEGMENT_S: f64 = 1.5;
/// How far above the spectrum's median a mode's peak must stand, dB.
pub const PEAK_DB: f64 = 30.0;
/// The least relative frequency difference between two modes.
pub const APART: f64 = 0.10;
/// How far a mode's peak must stand over its surroundings ([`local_prominence`]), dB.
pub const LOCAL_PROMINENCE_DB: f64 = 10.0;
/// Modes kept per signal.
pub const MAX_MODES: usize = 10;
/// The lowest frequency a mode is looked for at, Hz.
pub const MIN_HZ: f64 = 20.0;
/// Width of the band-pass around a mode, Hz.
pub const BAND_HZ: f64 = 20.0;
/// Decays faster than this, 1/s, are beyond what the band resolves.
pub const DECAY_LIMIT_PER_S: f64 = std::f64::consts::PI * BAND_HZ;
/// Samples of the decay envelope over the segment.
const ENVELOPE_SAMPLES: usize = 2048;
/// A band's envelope rising this much over its lowest since the fit began is the next
/// strike, which ends the fit, dB.
const RISE_DB: f64 = 3.0;
/// The least fall a fit spans, dB: less leaves the line to the noise.
const MIN_FALL_DB: f64 = 12.0;
/// How far above the band's noise a fit stops, dB: there the noise's amplitude is a tenth of
/// the ring's and, adding to it in phase or against it, moves the envelope by under 1 dB;
/// nearer, it bends the line.
const NOISE_MARGIN_DB: f64 = 20.0;
/// The band's Gaussian response in time: its standard deviation, 1 / (2 pi sigma_f), s
/// (18.7 ms for a 20 Hz band). Its energy falls as exp(-t^2 / sigma_t^2) either side of a
/// strike: 39 dB in 3 sigma_t, 109 dB in 5.
fn response_s() -> f64 {
    let sigma_hz = BAND_HZ / (8.0 * std::f64::consts::LN_2).sqrt();
    1.0 / (std::f64::consts::TAU * sigma_hz)
}
/// The frames of the spectrum's average, samples (186 ms at 44.1 kHz: 5.4 Hz bins).
const WELCH_FRAME: usize = 8192;
/// A peak is the highest bin this many bins either side (a Hann window's first side lobe lies
/// 2.5 bins out).
const PEAK_REACH: usize = 3;

/// One fitted mode.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FittedMode {
    pub frequency_hz: f64,
    /// The peak's height above the spectrum's median, dB.
    pub prominence_db: f64,
    /// Amplitude decay rate, 1/s: the mode rings as exp(-decay t). `None` where the envelope
    /// gave no line to fit or the decay is beyond [`DECAY_LIMIT_PER_S`].
    pub decay_per_s: Option<f64>,
}

/// The modes of `signal` at `rate` Hz (the segment to fit, already cut at the first strike),
/// loudest first; their decays are fitted before `until_s` (the next strike, s into the
/// segment) where one is given.
pub fn fit(signal: &[f32], rate: u32, until_s: Option<f64>) -> Vec<FittedMode> {
    let rate = f64::from(rate);
    let n = signal.len().min((SEGMENT_S * rate).round() as usize);
    if n < 1024 {
        return Vec::new();
    }
    let signal = &signal[..n];
    // Welch's average of Hann-windowed frames: the comb that several strikes in one segment
    // lay over a single transform's spectrum (ripples a strike interval apart, each a local
    // peak high on a strong mode's skirt) averages out, and so does the noise's scatter.
    let frame = WELCH_FRAME.min(1 << n.ilog2());
    let welch = Stft::new(StftConfig {
        n_fft: frame,
        win_length: frame,
        hop: frame / 4,
        center: false,
        normalization: Normalization::None,
        power: 2.0,
    });
    let mut power = vec![0.0; welch.bins()];
    let mut frames = 0usize;
    welch.for_each_frame(signal, |_, bins| {
        for (p, b) in power.iter_mut().zip(bins) {
            *p += b;
        }
        frames += 1;
    });
    let db: Vec<f64> = power
        .iter()
        .map(|p| 10.0 * (p / frames.max(1) as f64).max(1e-300).log10())
        .collect();
    let bin_hz = rate / frame as f64;
    let first = ((MIN_HZ / bin_hz).ceil() as usize).max(PEAK_REACH);
    let last = db.len().saturating_sub(PEAK_REACH + 1);
    if first >= last {
        return Vec::new();
    }
    let mut sorted = db[first..=last].to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    // The noise's variance per sample: a periodic Hann window of N samples passes 3 N / 8 of
    // white noise's power into each bin.
    let noise_variance = 10f64.powf(median / 10.0) / (3.0 * frame as f64 / 8.0);
    let mut peaks: Vec<(f64, f64)> = (first..=last)
        .filter(|&k| {
            let around = &db[k - PEAK_REACH..=k + PEAK_REACH];
            db[k] >= median + PEAK_DB
                && db[k] > db[k - 1]
                && around.iter().all(|&v| v <= db[k])
                && local_prominence(&db, k) >= LOCAL_PROMINENCE_DB
        })
        .map(|k| {
            // The parabola through the three bins' dB values has its vertex at k + shift.
            let (l, c, r) = (db[k - 1], db[k], db[k + 1]);
            let curvature = l - 2.0 * c + r;
            let shift = if curvature < 0.0 {
                0.5 * (l - r) / curvature
            } else {
                0.0
            };
            ((k as f64 + shift) * bin_hz, c - median)
        })
        .collect();
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut kept: Vec<(f64, f64)> = Vec::new();
    for (f, prominence) in peaks {
        if kept.len() == MAX_MODES {
            break;
        }
        if kept.iter().all(|&(g, _)| (f - g).abs() >= APART * f.min(g)) {
            kept.push((f, prominence));
        }
    }
    // The segment's whole transform, unwindowed, for the bands' envelopes.
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let mut input: Vec<f64> = signal.iter().map(|&x| f64::from(x)).collect();
    let mut plain = fft.make_output_vec();
    fft.process(&mut input, &mut plain)
        .expect("buffers sized by the plan");
    let plain_bin_hz = rate / n as f64;
    let mut inverse = FftPlanner::<f64>::new();
    let ifft = inverse.plan_fft_inverse(ENVELOPE_SAMPLES);
    let envelope_dt = n as f64 / rate / ENVELOPE_SAMPLES as f64;
    kept.into_iter()
        .map(|(frequency_hz, prominence_db)| {
            let decay = decay(
                &plain,
                frequency_hz,
                plain_bin_hz,
                &*ifft,
                envelope_dt,
                until_s,
                noise_variance,
            );
            FittedMode {
                frequency_hz,
                prominence_db,
                decay_per_s: decay.filter(|&d| d > 0.0 && d <= DECAY_LIMIT_PER_S),
            }
        })
        .collect()
}

/// The decay rate of the mode at `frequency_hz`, 1/s, from the rectangular-window spectrum
/// `plain` (bins `bin_hz` apart), its envelope sampled every `dt` s and fitted before
/// `until_s`; `None` where the envelope has no falling stretch to fit.
fn decay(
    plain: &[Complex<f64>],
    frequency_hz: f64,
    bin_hz: f64,
    ifft: &dyn rustfft::Fft<f64>,
    dt: f64,
    until_s: Option<f64>,
    noise_variance: f64,
) -> Option<f64> {
    // The analytic signal of the band, shifted down to 0 Hz: the mode's bins, weighted by the
    // Gaussian band, placed around bin 0 of a short transform (a band this narrow needs few
    // samples), whose magnitude is the band's envelope sampled over the whole segment.
    let sigma_hz = BAND_HZ / (8.0 * std::f64::consts::LN_2).sqrt();
    let centre = (frequency_hz / bin_hz).round() as isize;
    let half = (2.0 * BAND_HZ / bin_hz).ceil() as isize;
    if 2 * half + 1 >= ENVELOPE_SAMPLES as isize {
        return None;
    }
    let mut band = vec![Complex::new(0.0, 0.0); ENVELOPE_SAMPLES];
    let mut weights_squared = 0.0;
    for j in -half..=half {
        let k = centre + j;
        if k < 0 || k as usize >= plain.len() {
            continue;
        }
        let offset_hz = k as f64 * bin_hz - frequency_hz;
        let weight = (-0.5 * (offset_hz / sigma_hz).powi(2)).exp();
        weights_squared += weight * weight;
        band[j.rem_euclid(ENVELOPE_SAMPLES as isize) as usize] = plain[k as usize] * weight;
    }
    ifft.process(&mut band);
    let level: Vec<f64> = band
        .iter()
        .map(|z| 10.0 * z.norm_sqr().max(1e-300).log10())
        .collect();
    // The noise's mean energy in this band: white noise of variance s^2 gives each bin of the
    // segment's n-point transform n s^2, and the unnormalised inverse sums the weighted bins.
    let n = 2.0 * (plain.len() - 1) as f64;
    let noise = 10.0 * (n * weights_squared * noise_variance).max(1e-300).log10();
    // The first strike's ring only: up to where the band's response to the next strike, which
    // reaches back before its onset, is 109 dB down.
    let end = until_s.map_or(level.len(), |t| {
        (((t - 5.0 * response_s()) / dt).floor().max(0.0) as usize).min(level.len())
    });
    let level = &level[..end];
    let (peak_at, &top) = level.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    let range = top - noise;
    // From the 90 % point (top to noise), and no sooner than the band's response has let go
    // of the onset; to the 10 % point, but no nearer the noise than NOISE_MARGIN_DB, or to
    // where the next strike lifts the band again, whichever comes first.
    let settled = peak_at + (3.0 * response_s() / dt).ceil() as usize;
    let from = (peak_at
        + level[peak_at..]
            .iter()
            .position(|&l| l <= top - 0.1 * range)?)
    .max(settled);
    if from >= level.len() {
        return None;
    }
    let stop = noise + (0.1 * range).max(NOISE_MARGIN_DB);
    let mut lowest = level[from];
    let mut to = from;
    for (i, &l) in level.iter().enumerate().skip(from) {
        if l > lowest + RISE_DB {
            break;
        }
        lowest = lowest.min(l);
        to = i;
        if l <= stop {
            break;
        }
    }
    if level[from] - lowest < MIN_FALL_DB {
        return None;
    }
    let points: Vec<(f64, f64)> = (from..=to).map(|i| (i as f64 * dt, level[i])).collect();
    let slope = slope(&points)?;
    // Energy in dB falls as -20 d t / ln 10 for an amplitude exp(-d t).
    Some(-slope * std::f64::consts::LN_10 / 20.0)
}

/// How far bin `k` stands over the higher of the lowest points within half of [`APART`] of its
/// frequency on either side (at least [`PEAK_REACH`] + 1 bins), dB: a ripple on a slope (a
/// strike's onset splatters a little over the whole spectrum) stands over nothing.
fn local_prominence(db: &[f64], k: usize) -> f64 {
    let reach = ((0.5 * APART * k as f64).round() as usize).max(PEAK_REACH + 1);
    let left = db[k.saturating_sub(reach)..k]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let right = db[k + 1..(k + 1 + reach).min(db.len())]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    db[k] - left.max(right)
}

/// The least-squares slope through `points`; `None` for fewer than three.
fn slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mean_x = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mean_y = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mean_x).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mean_x) * (p.1 - mean_y)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// `b`'s frequency against `a`'s, cents.
pub fn cents(a_hz: f64, b_hz: f64) -> f64 {
    1200.0 * (b_hz / a_hz).log2()
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: u32 = 44_100;

    /// Modes (frequency, amplitude, decay) ringing from t = 0 for `seconds`, over noise 100 dB
    /// below the loudest.
    fn ring(modes: &[(f64, f64, f64)], seconds: f64) -> Vec<f32> {
        let mut noise = 0x9e37_79b9_7f4a_7c15u64;
        (0..(seconds * f64::from(RATE)) as usize)
            .map(|n| {
                let t = n as f64 / f64::from(RATE);
                noise ^= noise << 13;
                noise ^= noise >> 7;
                noise ^= noise << 17;
                let hiss = 1e-5 * ((noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                let tone: f64 = modes
                    .iter()
                    .map(|&(f, a, d)| a * (-d * t).exp() * (std::f64::consts::TAU * f * t).sin())
                    .sum();
                (tone + hiss) as f32
            })
            .collect()
    }

    #[test]
    fn modes_are_recovered_in_frequency_and_decay() {
        let truth = [(523.0, 0.3, 6.0), (1250.0, 0.2, 15.0), (3100.0, 0.1, 30.0)];
        let fitted = fit(&ring(&truth, 2.0), RATE, None);
        assert_eq!(fitted.len(), 3, "{fitted:?}");
        for &(f, _, d) in &truth {
            let m = fitted
                .iter()
                .min_by(|a, b| {
                    cents(f, a.frequency_hz)
                        .abs()
                        .total_cmp(&cents(f, b.frequency_hz).abs())
                })
                .unwrap();
            assert!(
                cents(f, m.frequency_hz).abs() < 2.0,
                "{f} Hz fitted at {m:?}"
            );
            let fitted_decay = m.decay_per_s.expect("a resolved decay");
            assert!(
                (fitted_decay / d - 1.0).abs() < 0.03,
                "decay {d} fitted as {fitted_decay}"
            );
        }
        // Loudest first.
        assert_eq!(fitted[0].frequency_hz.round(), 523.0);
    }

    #[test]
    fn modes_closer_than_a_tenth_are_one_and_a_fast_decay_is_unresolved() {
        let fitted = fit(
            &ring(&[(1000.0, 0.3, 5.0), (1060.0, 0.1, 5.0)], 1.0),
            RATE,
            None,
        );
        assert_eq!(fitted.len(), 1, "{fitted:?}");
        // Found, but faster than the band resolves (the fit would give the band's own fall).
        let fast = fit(&ring(&[(2000.0, 0.3, 150.0)], 1.0), RATE, None);
        assert_eq!(fast.len(), 1, "{fast:?}");
        assert!((fast[0].frequency_hz - 2000.0).abs() < 1.0, "{fast:?}");
        assert_eq!(fast[0].decay_per_s, None, "{fast:?}");
    }

    #[test]
    fn silence_and_short_signals_have_no_modes() {
        assert!(fit(&vec![0.0; 44_100], RATE, None).is_empty());
        assert!(fit(&ring(&[(440.0, 0.5, 3.0)], 0.01), RATE, None).is_empty());
    }

    #[test]
    fn cents_are_an_octave_per_1200() {
        assert!((cents(440.0, 880.0) - 1200.0).abs() < 1e-9);
        assert!((cents(880.0, 440.0) + 1200.0).abs() < 1e-9);
    }
}
