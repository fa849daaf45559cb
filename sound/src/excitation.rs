//! Audio-rate contact forces: the Hertz pulse of an impact and the friction force of a sliding
//! contact, sampled as the impulse each audio sample receives (so that the samples of a pulse
//! sum to exactly its impulse, wherever inside a sample its onset falls).

use std::f64::consts::PI;

/// Duration of a Hertz impact, s (Johnson, Contact Mechanics, 11.2):
/// tau = 2.87 (m*^2 / (R* E*^2 v))^(1/5), from the reduced mass m*, radius R* and plane-strain
/// modulus E* of the pair and the approach speed v. It shrinks as v^(-1/5): a faster impact is
/// a shorter pulse with more high-frequency energy.
pub fn hertz_duration(reduced_mass: f64, reduced_radius: f64, modulus: f64, speed: f64) -> f64 {
    2.87 * (reduced_mass.powi(2) / (reduced_radius * modulus.powi(2) * speed)).powf(0.2)
}

/// Combines two values as 1 / (1/a + 1/b), where infinity stands for a rigid, fixed or flat
/// side (infinite mass, modulus or radius).
pub fn reduced(a: f64, b: f64) -> f64 {
    1.0 / (a.recip() + b.recip())
}

/// The impulse (N s) delivered in each sample by a half-sine force pulse of impulse `impulse`
/// and duration `tau` starting at `onset` (s): sample k covers [(k - 1/2) T, (k + 1/2) T].
/// Returns the first sample index and the impulses, or `None` where it starts after `len`.
pub fn half_sine_impulses(
    onset: f64,
    tau: f64,
    impulse: f64,
    sample_rate: f64,
    len: usize,
) -> Option<(usize, Vec<f32>)> {
    let t = 1.0 / sample_rate;
    let first = ((onset / t) + 0.5).floor().max(0.0) as usize;
    if first >= len {
        return None;
    }
    // Impulse delivered between onset and onset + s: J (1 - cos(pi s / tau)) / 2.
    let delivered = |s: f64| 0.5 * impulse * (1.0 - (PI * s.clamp(0.0, tau) / tau).cos());
    let mut samples = Vec::new();
    let mut k = first;
    loop {
        let (a, b) = ((k as f64 - 0.5) * t - onset, (k as f64 + 0.5) * t - onset);
        samples.push((delivered(b) - delivered(a)) as f32);
        k += 1;
        if b >= tau || k >= len {
            break;
        }
    }
    Some((first, samples))
}

/// A random surface profile's slope along the sliding path, tabulated every quarter
/// correlation length and read out at the contact's travelled distance: van den Doel et al.'s
/// "phonograph needle". Level follows the normal force, colour the slip speed.
pub struct SurfaceProfile {
    slopes: Vec<f32>,
    spacing: f64,
}

impl SurfaceProfile {
    const LEN: usize = 1 << 16;

    /// A profile with rms slope `rms` and correlation length `correlation` (m), drawn from `rng`
    /// (the surface is part of the scene: the same seed, the same board).
    pub fn new(rms: f64, correlation: f64, rng: &mut impl rand::Rng) -> Self {
        use rand::RngExt;
        let spacing = correlation / 4.0;
        let a = (-spacing / correlation).exp();
        let mut slopes = Vec::with_capacity(Self::LEN);
        let mut y = 0.0f64;
        // Exponentially correlated (first-order Gauss-Markov) slopes, run in for 64 samples.
        for k in 0..Self::LEN + 64 {
            let white: f64 = rng.random_range(-1.0..1.0) * 3f64.sqrt();
            y = a * y + (1.0 - a * a).sqrt() * white;
            if k >= 64 {
                slopes.push(y);
            }
        }
        let measured = (slopes.iter().map(|s| s * s).sum::<f64>() / slopes.len() as f64).sqrt();
        Self {
            slopes: slopes.iter().map(|s| (s * rms / measured) as f32).collect(),
            spacing,
        }
    }

    /// The slope at travelled distance `x` (m), linearly interpolated; the profile repeats
    /// every 2^16 spacings.
    pub fn slope(&self, x: f64) -> f32 {
        let u = x / self.spacing;
        let i = u.floor();
        let frac = (u - i) as f32;
        let i = (i as i64).rem_euclid(Self::LEN as i64) as usize;
        let j = (i + 1) % Self::LEN;
        self.slopes[i] + frac * (self.slopes[j] - self.slopes[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pulse_delivers_its_impulse_wherever_its_onset_falls() {
        for onset in [0.01, 0.010_011, 0.010_017_3] {
            for tau in [2e-5, 1.3e-4, 2.1e-3] {
                let (first, s) = half_sine_impulses(onset, tau, 0.03, 44100.0, 1 << 20).unwrap();
                let total: f64 = s.iter().map(|&x| f64::from(x)).sum();
                assert!((total - 0.03).abs() < 1e-7, "{onset} {tau}: {total}");
                assert_eq!(first, (onset * 44100.0 + 0.5).floor() as usize);
                assert!(s.len() as f64 <= tau * 44100.0 + 2.0);
            }
        }
        assert!(half_sine_impulses(5.0, 1e-4, 1.0, 44100.0, 44100).is_none());
    }

    #[test]
    fn hertz_duration_matches_the_scaling_laws() {
        // A 0.5 g polypropylene bead on ABS at 0.3 m/s: about 0.1 ms (typical Hertz contacts last 0.1-0.5 ms).
        let e = reduced(
            1.5e9 / (1.0 - 0.42f64.powi(2)),
            2.3e9 / (1.0 - 0.35f64.powi(2)),
        );
        let tau = hertz_duration(5e-4, 0.005, e, 0.3);
        assert!(tau > 5e-5 && tau < 3e-4, "{tau}");
        // v^(-1/5), m^(2/5), R^(-1/5).
        let ratio = hertz_duration(5e-4, 0.005, e, 0.3 * 32.0) / tau;
        assert!((ratio - 0.5).abs() < 1e-9);
        let ratio = hertz_duration(5e-4 * 32f64.sqrt(), 0.005, e, 0.3) / tau;
        assert!((ratio - 2.0).abs() < 1e-9);
        assert_eq!(reduced(2.0, f64::INFINITY), 2.0);
    }

    #[test]
    fn the_surface_profile_has_the_requested_roughness_and_correlation() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let p = SurfaceProfile::new(0.03, 0.0005, &mut rng);
        let n = 20000;
        let xs: Vec<f32> = (0..n).map(|k| p.slope(k as f64 * 0.000125)).collect();
        let rms = (xs.iter().map(|x| x * x).sum::<f32>() / n as f32).sqrt();
        assert!((rms - 0.03).abs() < 0.003, "{rms}");
        // Correlation at one correlation length: exp(-1).
        let lag = 4;
        let c: f32 = xs.windows(lag + 1).map(|w| w[0] * w[lag]).sum::<f32>()
            / (n - lag) as f32
            / (rms * rms);
        assert!((c - (-1f32).exp()).abs() < 0.08, "{c}");
    }
}
