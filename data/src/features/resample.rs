//! Band-limited sample-rate conversion, for the features and the audio-similarity metric.

use rubato::audioadapter_buffers::direct::SequentialSliceOfVecs;
use rubato::{Fft, FixedSync, Resampler, WindowFunction};
use thiserror::Error;

#[derive(Debug, Error)]
#[error("resampling {from} Hz to {to} Hz: {reason}")]
pub struct ResampleError {
    pub from: u32,
    pub to: u32,
    pub reason: String,
}

/// The rates the resampler converts between, Hz: telephone audio to eight times CD. Outside
/// them rubato's filter plan grows with the rates' ratio (a rate near 2^32 Hz asks it for
/// gigabytes) and nothing a microphone records is there.
pub const RATES: std::ops::RangeInclusive<u32> = 8_000..=384_000;

/// The largest sample magnitude resampled: a million times full scale, far beyond any sound
/// and far below where the FFT's sums overflow f32.
pub const MAX_MAGNITUDE: f32 = 1e6;

/// Resamples each channel from `from` to `to` Hz with rubato's FFT resampler (band-limited,
/// its anti-aliasing filter below the lower Nyquist frequency), delay-compensated: the output
/// is aligned with the input and `ceil(len * to / from)` long.
///
/// Rates outside [`RATES`] and samples that are not finite or beyond [`MAX_MAGNITUDE`] are
/// refused before rubato sees them: its FFTs overflow on samples near f32's limit, and a NaN
/// or an infinity there panics inside it. (A recording is held to full scale before it gets
/// here, by `recording`; a resampled one may overshoot full scale a little, which is sound.)
pub fn resample(channels: &[Vec<f32>], from: u32, to: u32) -> Result<Vec<Vec<f32>>, ResampleError> {
    let error = |reason: String| ResampleError { from, to, reason };
    if from == to {
        return Ok(channels.to_vec());
    }
    for rate in [from, to] {
        if !RATES.contains(&rate) {
            return Err(error(format!(
                "{rate} Hz is outside the rates it converts ({}-{} Hz)",
                RATES.start(),
                RATES.end()
            )));
        }
    }
    for (c, channel) in channels.iter().enumerate() {
        if let Some(i) = channel
            .iter()
            .position(|x| x.is_nan() || x.abs() > MAX_MAGNITUDE)
        {
            return Err(error(format!(
                "sample {i} of channel {c} is {}, beyond the {MAX_MAGNITUDE:e} it resamples",
                channel[i]
            )));
        }
    }
    let len = channels.iter().map(Vec::len).min().unwrap_or(0);
    if channels.is_empty() || len == 0 {
        return Ok(vec![Vec::new(); channels.len()]);
    }
    RESAMPLERS.with(|cache| {
        let mut cache = cache.borrow_mut();
        let key = (from, to, channels.len());
        let resampler = match cache.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => {
                let r = e.into_mut();
                r.reset();
                r
            }
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(new_resampler(from, to, channels.len()).map_err(error)?)
            }
        };
        run(resampler, channels, len).map_err(error)
    })
}

thread_local! {
    /// Planned resamplers by (from, to, channels), one set per thread: planning the FFTs and
    /// the filter costs more than resampling a 4 s clip.
    static RESAMPLERS: std::cell::RefCell<std::collections::HashMap<(u32, u32, usize), Fft<f32>>> =
        std::cell::RefCell::new(std::collections::HashMap::new());
}

fn new_resampler(from: u32, to: u32, channels: usize) -> Result<Fft<f32>, String> {
    let gcd = gcd(from as usize, to as usize);
    // Input chunks of four of the ratio's periods (40 ms at 44.1 -> 11 kHz): rubato sizes its
    // FFT filter by the chunk, and this length keeps 5 kHz within 0.1 dB at 11 kHz while
    // 5.8 kHz and above are more than 130 dB down (tests below); longer chunks only cost.
    let period = from as usize / gcd;
    let chunk = period * 4;
    // One FFT block per chunk (rubato's `new` splits chunks into ~256-frame blocks, whose
    // short filter rolls off from 3 kHz at 11 kHz).
    Fft::<f32>::new_custom(
        from as usize,
        to as usize,
        chunk,
        1,
        channels,
        WindowFunction::BlackmanHarris2,
        FixedSync::Input,
    )
    .map_err(|e| e.to_string())
}

fn run(
    resampler: &mut Fft<f32>,
    channels: &[Vec<f32>],
    len: usize,
) -> Result<Vec<Vec<f32>>, String> {
    let error = |e: &dyn std::fmt::Display| e.to_string();
    // The adapter reads the first `len` frames of each channel.
    let input = SequentialSliceOfVecs::new(channels, channels.len(), len).map_err(|e| error(&e))?;
    let out_len = resampler.process_all_needed_output_len(len);
    let mut output = vec![vec![0.0f32; out_len]; channels.len()];
    let mut output_adapter = SequentialSliceOfVecs::new_mut(&mut output, channels.len(), out_len)
        .map_err(|e| error(&e))?;
    let (_, produced) = resampler
        .process_all_into_buffer(&input, &mut output_adapter, len, None)
        .map_err(|e| error(&e))?;
    for c in &mut output {
        c.truncate(produced);
    }
    Ok(output)
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(f: f64, rate: u32, seconds: f64) -> Vec<f32> {
        (0..(seconds * f64::from(rate)) as usize)
            .map(|n| (std::f64::consts::TAU * f * n as f64 / f64::from(rate)).sin() as f32)
            .collect()
    }

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn resampling_keeps_in_band_tones_and_removes_what_would_alias() {
        let out = resample(&[sine(1000.0, 44100, 1.0)], 44100, 11000).unwrap();
        assert_eq!(out[0].len(), 11000);
        let middle = &out[0][1000..10000];
        let gain_db = 20.0 * (rms(middle) * 2f64.sqrt()).log10();
        assert!(gain_db.abs() < 0.1, "{gain_db} dB");
        // Aligned with the input within a fraction of a sample (rubato's FFT resampler leaves
        // about an eighth of an output sample).
        let expected = sine(1000.0, 11000, 1.0);
        let err = middle
            .iter()
            .zip(&expected[1000..10000])
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum::<f64>();
        assert!((err / 9000.0).sqrt() < 0.08);
        let out = resample(&[sine(7000.0, 44100, 1.0)], 44100, 11000).unwrap();
        let gain_db = 20.0 * (rms(&out[0][1000..10000]) * 2f64.sqrt()).log10();
        assert!(gain_db < -60.0, "{gain_db} dB");
    }
}

#[cfg(test)]
mod quality {
    use super::*;

    /// Amplitude and frequency of the strongest component of `x` at `rate` (a Hann-windowed
    /// DFT scanned finely around the expected frequency).
    fn tone(x: &[f32], rate: f64, near: f64) -> (f64, f64) {
        let n = x.len();
        let window: Vec<f64> = (0..n)
            .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
            .collect();
        let gain: f64 = window.iter().sum::<f64>() / 2.0;
        let mut best = (0.0, near);
        let mut f = near - 5.0;
        while f <= near + 5.0 {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, (&v, w)) in x.iter().zip(&window).enumerate() {
                let phase = std::f64::consts::TAU * f * i as f64 / rate;
                re += f64::from(v) * w * phase.cos();
                im -= f64::from(v) * w * phase.sin();
            }
            let amplitude = (re * re + im * im).sqrt() / gain;
            if amplitude > best.0 {
                best = (amplitude, f);
            }
            f += 0.25;
        }
        best
    }

    fn sine(f: f64, seconds: f64) -> Vec<f32> {
        (0..(seconds * 44100.0) as usize)
            .map(|n| (std::f64::consts::TAU * f * n as f64 / 44100.0).sin() as f32)
            .collect()
    }

    #[test]
    fn in_band_tones_keep_frequency_and_level_and_the_rest_is_removed() {
        // Below 11 kHz's Nyquist frequency (5.5 kHz), through rubato's passband.
        for f in [50.0, 440.0, 1000.0, 2500.0, 4000.0, 5000.0] {
            let out = resample(&[sine(f, 0.5)], 44100, 11000).unwrap();
            let middle = &out[0][1100..4400];
            let (amplitude, found) = tone(middle, 11000.0, f);
            let db = 20.0 * amplitude.log10();
            eprintln!("{f} Hz: {db:+.4} dB at {found} Hz");
            assert!(db.abs() < 0.1, "{f} Hz: {db:.3} dB");
            assert!((found - f).abs() <= 0.5, "{f} Hz came out at {found} Hz");
        }
        // Above it: what would alias into the band is at least 60 dB down.
        for f in [5800.0, 7000.0, 10000.0, 15000.0, 21000.0] {
            let out = resample(&[sine(f, 0.5)], 44100, 11000).unwrap();
            let middle = &out[0][1100..4400];
            let peak = middle.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            let db = 20.0 * f64::from(peak).log10();
            eprintln!("{f} Hz: peak {db:.1} dB");
            assert!(db < -60.0, "{f} Hz: {db:.1} dB");
        }
    }
}

#[cfg(test)]
mod hostile {
    use super::*;

    /// Row by row: what reaches rubato, and what is refused before it (no row may panic).
    #[test]
    fn boundary_rates_and_samples_are_resampled_or_refused_never_a_panic() {
        let clip = |x: f32| vec![vec![0.1f32, x, -0.2, 0.3]; 2];
        let rows: [(u32, u32, f32, bool); 12] = [
            (44_100, 11_000, 1.0, true),
            (44_100, 11_000, MAX_MAGNITUDE, true),
            (44_100, 11_000, -MAX_MAGNITUDE * 1.01, false),
            (44_100, 11_000, 1e38, false),
            (44_100, 11_000, f32::MAX, false),
            (44_100, 11_000, f32::INFINITY, false),
            (44_100, 11_000, f32::NAN, false),
            (8_000, 11_000, 0.5, true),
            (384_000, 11_000, 0.5, true),
            (7_999, 11_000, 0.5, false),
            (384_001, 11_000, 0.5, false),
            (u32::MAX, 11_000, 0.5, false),
        ];
        for (from, to, x, ok) in rows {
            let got = resample(&clip(x), from, to);
            assert_eq!(got.is_ok(), ok, "{from} -> {to} Hz, {x}: {:?}", got.err());
            if let Ok(out) = got {
                assert!(out.iter().flatten().all(|v| v.is_finite()), "{from}, {x}");
            }
        }
    }
}
