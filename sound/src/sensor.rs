//! The contact microphone and the converter: piezo high-pass, disc resonance, preamp gain,
//! noise floor, quantisation and clipping.

use super::params::Sensor;
use biquad::{Biquad, Coefficients, DirectForm2Transposed, ToHertz, Type};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// The sensor's linear part, in the order the signal meets it.
pub struct SensorChain {
    highpass: DirectForm2Transposed<f32>,
    resonance: DirectForm2Transposed<f32>,
    /// Full-scale units per m/s of surface velocity.
    gain: f32,
}

/// The piezo into its load is exactly first order, which the biquad crate's designs (all
/// second order) are not: its bilinear-transform coefficients, in the crate's filter form.
fn first_order_highpass(corner_hz: f64, sample_rate: f64) -> Coefficients<f32> {
    let k = (std::f64::consts::PI * corner_hz / sample_rate).tan();
    Coefficients {
        b0: (1.0 / (1.0 + k)) as f32,
        b1: (-1.0 / (1.0 + k)) as f32,
        b2: 0.0,
        a1: ((k - 1.0) / (k + 1.0)) as f32,
        a2: 0.0,
    }
}

impl SensorChain {
    pub fn new(sensor: &Sensor, sample_rate: f64) -> Result<Self, String> {
        let nyquist = sample_rate / 2.0;
        if !(sensor.highpass_hz() > 0.0 && sensor.highpass_hz() < nyquist) {
            return Err(format!(
                "the piezo high-pass at {:.1} Hz (load_ohm, capacitance_f) is outside 0..{nyquist} Hz",
                sensor.highpass_hz()
            ));
        }
        let resonance = Coefficients::<f32>::from_params(
            Type::PeakingEQ(sensor.resonance_gain_db as f32),
            (sample_rate as f32).hz(),
            (sensor.resonance_hz as f32).hz(),
            sensor.resonance_q as f32,
        )
        .map_err(|e| {
            format!(
                "resonance_hz {} / resonance_q {}: {e:?}",
                sensor.resonance_hz, sensor.resonance_q
            )
        })?;
        if !(2..=16).contains(&sensor.bits) {
            return Err(format!(
                "bits {}: the converter model handles 2 to 16 bits (the dataset stores 16-bit PCM)",
                sensor.bits
            ));
        }
        if sensor.full_scale_velocity_m_s.is_nan() || sensor.full_scale_velocity_m_s <= 0.0 {
            return Err(format!(
                "full_scale_velocity_m_s must be positive, not {}",
                sensor.full_scale_velocity_m_s
            ));
        }
        Ok(Self {
            highpass: DirectForm2Transposed::<f32>::new(first_order_highpass(
                sensor.highpass_hz(),
                sample_rate,
            )),
            resonance: DirectForm2Transposed::<f32>::new(resonance),
            gain: (1.0 / sensor.full_scale_velocity_m_s) as f32,
        })
    }

    /// This chain for a microphone `db` more sensitive than the sensor's (0 changes nothing).
    pub fn with_gain_db(mut self, db: f64) -> Self {
        if db != 0.0 {
            self.gain = (f64::from(self.gain) * 10f64.powf(db / 20.0)) as f32;
        }
        self
    }

    /// Surface velocity (m/s) to the converter's input (full-scale units), in place: linear,
    /// before noise, quantisation and clipping.
    pub fn apply(&mut self, signal: &mut [f32]) {
        apply_channels(std::slice::from_mut(self), &mut [signal]);
    }

    fn step(&mut self, x: f32) -> f32 {
        self.gain * self.resonance.run(self.highpass.run(x))
    }

    /// Filter states below this are zero: in the silence between sounds they would otherwise
    /// decay into subnormal floats, whose arithmetic is tens of times slower.
    fn flush(&mut self) {
        const TINY: f32 = 1e-30;
        for s in [
            &mut self.highpass.s1,
            &mut self.highpass.s2,
            &mut self.resonance.s1,
            &mut self.resonance.s2,
        ] {
            if s.abs() < TINY {
                *s = 0.0;
            }
        }
    }
}

/// Samples between flushes of the filters' tiny states.
const BLOCK: usize = 64;

/// Runs `chains[c]` over `signals[c]` in place, the channels interleaved sample by sample: their
/// filter recursions are independent, so the processor overlaps them.
pub fn apply_channels<S: AsMut<[f32]>>(chains: &mut [SensorChain], signals: &mut [S]) {
    let len = signals
        .iter_mut()
        .map(|s| s.as_mut().len())
        .min()
        .unwrap_or(0);
    let mut start = 0;
    while start < len {
        let end = (start + BLOCK).min(len);
        for n in start..end {
            for (chain, signal) in chains.iter_mut().zip(signals.iter_mut()) {
                let signal = signal.as_mut();
                signal[n] = chain.step(signal[n]);
            }
        }
        chains.iter_mut().for_each(SensorChain::flush);
        start = end;
    }
}

/// Fast, near-Gaussian noise of unit variance for the sensor's noise floor: the sum of four
/// uniform 16-bit draws from one 64-bit word (Irwin-Hall, exact to the fourth moment within
/// 10 %, bounded at 3.5 sigma). A Gaussian sampler per sample cost a third of the whole
/// synthesis; a noise floor needs its level and whiteness, not its far tails. PCG is
/// seeded from the episode's stream, so the noise is reproducible.
pub struct SensorNoise(Pcg64Mcg);

impl SensorNoise {
    pub fn new(rng: &mut impl Rng) -> Self {
        Self(Pcg64Mcg::seed_from_u64(rng.next_u64()))
    }

    pub fn sample(&mut self) -> f32 {
        let w = self.0.next_u64();
        let sum = (w & 0xffff) + ((w >> 16) & 0xffff) + ((w >> 32) & 0xffff) + (w >> 48);
        // Four uniforms on [0, 1): mean 2, variance 4/12.
        const SCALE: f32 = 1.0 / 65536.0;
        const INV_SD: f32 = 1.732_050_8; // sqrt(3)
        (sum as f32 * SCALE - 2.0) * INV_SD
    }
}

/// Adds the noise floor, quantises to the converter's bits and clips at full scale, every
/// channel in place, each with its own noise, the channels interleaved sample by sample so that
/// their noise generators' recursions overlap; returns how many samples of each clipped.
pub fn digitize_channels(
    signals: &mut [Vec<f32>],
    sensor: &Sensor,
    rng: &mut impl Rng,
) -> Vec<usize> {
    let mut noises: Vec<SensorNoise> = signals.iter().map(|_| SensorNoise::new(rng)).collect();
    let quantizer = Quantizer::new(sensor);
    let mut clipped = vec![0; signals.len()];
    let len = signals.iter().map(Vec::len).min().unwrap_or(0);
    for n in 0..len {
        for ((signal, noise), count) in signals.iter_mut().zip(&mut noises).zip(&mut clipped) {
            let (q, clip) = quantizer.convert(signal[n], noise.sample());
            signal[n] = q;
            *count += usize::from(clip);
        }
    }
    clipped
}

/// The converter: noise floor, rounding to 2^(bits - 1) levels a unit, saturation.
struct Quantizer {
    sigma: f32,
    levels: f32,
    step: f32,
}

impl Quantizer {
    fn new(sensor: &Sensor) -> Self {
        let levels = 2f32.powi(sensor.bits as i32 - 1);
        Self {
            sigma: 10f64.powf(sensor.noise_floor_dbfs / 20.0) as f32,
            levels,
            step: 1.0 / levels,
        }
    }

    /// The converted sample and whether it clipped.
    fn convert(&self, x: f32, noise: f32) -> (f32, bool) {
        let y = ((x + self.sigma * noise) * self.levels).clamp(-self.levels, self.levels - 1.0);
        let q = aurl_gym::wav::round_to_integer(y);
        (q * self.step, q <= -self.levels || q >= self.levels - 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor() -> Sensor {
        Sensor {
            capacitance_f: 15e-9,
            load_ohm: 47e3,
            resonance_hz: 3000.0,
            resonance_q: 3.0,
            resonance_gain_db: 6.0,
            full_scale_velocity_m_s: 0.5,
            noise_floor_dbfs: -80.0,
            bits: 16,
        }
    }

    fn gain_at(f: f64) -> f64 {
        let mut chain = SensorChain::new(&sensor(), 44100.0).unwrap();
        let n = 44100;
        let mut x: Vec<f32> = (0..n)
            .map(|i| (std::f64::consts::TAU * f * i as f64 / 44100.0).sin() as f32)
            .collect();
        chain.apply(&mut x);
        let tail = &x[n / 2..];
        let rms =
            (tail.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / tail.len() as f64).sqrt();
        rms * 2f64.sqrt() * 0.5 // per unit velocity, relative to 1 / full scale
    }

    #[test]
    fn the_piezo_is_a_high_pass_with_a_resonance() {
        assert!((sensor().highpass_hz() - 225.8).abs() < 0.5);
        // -3 dB at the corner, -20 dB/decade below it.
        assert!(
            (gain_at(225.8) - 0.5f64.sqrt()).abs() < 0.02,
            "{}",
            gain_at(225.8)
        );
        assert!((gain_at(22.58) - 0.0995).abs() < 0.01, "{}", gain_at(22.58));
        // +6 dB at the disc's resonance, flat between.
        assert!((gain_at(3000.0) - 2.0).abs() < 0.05, "{}", gain_at(3000.0));
        assert!((gain_at(12000.0) - 1.0).abs() < 0.1, "{}", gain_at(12000.0));
    }

    /// A microphone 6.02 dB more sensitive doubles its chain's output; 0 dB changes no bit.
    #[test]
    fn a_microphone_s_gain_scales_its_chain() {
        let run = |db: Option<f64>| {
            let chain = SensorChain::new(&sensor(), 44100.0).unwrap();
            let mut chain = match db {
                Some(db) => chain.with_gain_db(db),
                None => chain,
            };
            let mut x: Vec<f32> = (0..4410).map(|i| ((i as f32) * 0.37).sin()).collect();
            chain.apply(&mut x);
            x
        };
        let (plain, same, double) = (run(None), run(Some(0.0)), run(Some(20.0 * 2f64.log10())));
        assert_eq!(plain, same);
        for (a, b) in plain.iter().zip(&double) {
            assert!(
                (b - 2.0 * a).abs() <= 1e-6 * a.abs().max(1e-3),
                "{a} -> {b}"
            );
        }
    }

    #[test]
    fn digitizing_adds_the_noise_floor_quantises_and_clips() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut channels = vec![vec![0.0f32; 44100]];
        assert_eq!(digitize_channels(&mut channels, &sensor(), &mut rng), [0]);
        let silence = &channels[0];
        let rms = (silence.iter().map(|v| v * v).sum::<f32>() / 44100.0).sqrt();
        assert!((20.0 * rms.log10() + 80.0).abs() < 1.0, "{rms}");
        assert!(silence.iter().all(|v| (v * 32768.0).fract() == 0.0));
        let mut loud = vec![vec![0.5f32, 1.2, -3.0, 0.999]];
        assert_eq!(digitize_channels(&mut loud, &sensor(), &mut rng), [2]);
        assert_eq!(loud[0][1], 32767.0 / 32768.0);
        assert_eq!(loud[0][2], -1.0);
    }
}
