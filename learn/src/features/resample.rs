//! Band-limited sample-rate conversion, for the features and the audio-similarity metric.

use rubato::audioadapter_buffers::direct::SequentialSliceOfVecs;
use rubato::{Fft, FixedSync, Resampler};
use thiserror::Error;

#[derive(Debug, Error)]
#[error("resampling {from} Hz to {to} Hz: {reason}")]
pub struct ResampleError {
    pub from: u32,
    pub to: u32,
    pub reason: String,
}

/// Resamples each channel from `from` to `to` Hz with rubato's FFT resampler (band-limited,
/// its anti-aliasing filter below the lower Nyquist frequency), delay-compensated: the output
/// is aligned with the input and `ceil(len * to / from)` long.
pub fn resample(channels: &[Vec<f32>], from: u32, to: u32) -> Result<Vec<Vec<f32>>, ResampleError> {
    let error = |reason: String| ResampleError { from, to, reason };
    if from == to {
        return Ok(channels.to_vec());
    }
    let len = channels.iter().map(Vec::len).min().unwrap_or(0);
    if channels.is_empty() || len == 0 {
        return Ok(vec![Vec::new(); channels.len()]);
    }
    let gcd = gcd(from as usize, to as usize);
    // Input chunks of a few milliseconds, a whole number of the ratio's periods.
    let period = from as usize / gcd;
    let chunk = period * (1024 / period).max(1);
    let mut resampler = Fft::<f32>::new(
        from as usize,
        to as usize,
        chunk,
        channels.len(),
        FixedSync::Input,
    )
    .map_err(|e| error(e.to_string()))?;
    let trimmed: Vec<Vec<f32>> = channels.iter().map(|c| c[..len].to_vec()).collect();
    let input = SequentialSliceOfVecs::new(&trimmed, channels.len(), len)
        .map_err(|e| error(e.to_string()))?;
    let out_len = resampler.process_all_needed_output_len(len);
    let mut output = vec![vec![0.0f32; out_len]; channels.len()];
    let mut output_adapter = SequentialSliceOfVecs::new_mut(&mut output, channels.len(), out_len)
        .map_err(|e| error(e.to_string()))?;
    let (_, produced) = resampler
        .process_all_into_buffer(&input, &mut output_adapter, len, None)
        .map_err(|e| error(e.to_string()))?;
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
