//! Modes of vibration and the bank of resonators that rings them.
//!
//! A mode is a decaying complex phasor, z[n] = p z[n-1] + x[n] with p = exp((-d + i w) T): its
//! impulse response is exactly exp(-d t) cos(w t), the modal velocity response of a structure
//! to an impulsive force (van den Doel et al., FoleyAutomatic). A loss factor eta sets the decay
//! d = pi f eta, so higher modes die faster. The rotation form keeps frequency and decay exact in
//! f32 at the lowest modes, where the two-pole recursion's coefficient 2 r cos(w T) sits within
//! rounding of 2.

use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    pub frequency_hz: f64,
    pub loss_factor: f64,
}

impl Mode {
    /// Amplitude decay rate, 1/s.
    pub fn decay_rate(&self) -> f64 {
        PI * self.frequency_hz * self.loss_factor
    }
}

/// Bending stiffness over mass per area of a plate, sqrt(D / (rho h)), m^2/s.
pub fn plate_kappa(youngs_modulus: f64, poisson: f64, density: f64, thickness: f64) -> f64 {
    let d = youngs_modulus * thickness.powi(3) / (12.0 * (1.0 - poisson * poisson));
    (d / (density * thickness)).sqrt()
}

/// Mode (m, n) of a simply supported a x b plate: f = (pi / 2) kappa ((m/a)^2 + (n/b)^2).
pub fn plate_mode_frequency(kappa: f64, size: [f64; 2], m: u32, n: u32) -> f64 {
    let (m, n) = (f64::from(m), f64::from(n));
    0.5 * PI * kappa * ((m / size[0]).powi(2) + (n / size[1]).powi(2))
}

/// Every (m, n) mode of the plate up to `max_hz`, lowest first.
pub fn plate_modes(kappa: f64, size: [f64; 2], max_hz: f64) -> Vec<(u32, u32, f64)> {
    let mut modes = Vec::new();
    for m in 1.. {
        if plate_mode_frequency(kappa, size, m, 1) > max_hz {
            break;
        }
        for n in 1.. {
            let f = plate_mode_frequency(kappa, size, m, n);
            if f > max_hz {
                break;
            }
            modes.push((m, n, f));
        }
    }
    modes.sort_by(|a, b| a.2.total_cmp(&b.2));
    modes
}

/// Bending-wave group speed on a plate at `frequency`, m/s: twice the phase speed
/// sqrt(kappa w) (thin-plate theory).
pub fn bending_group_speed(kappa: f64, frequency: f64) -> f64 {
    2.0 * (kappa * 2.0 * PI * frequency).sqrt()
}

/// The phasors of a set of modes, struct-of-arrays so that the per-sample update vectorises.
#[derive(Clone, Debug, Default)]
pub struct ModalBank {
    re: Vec<f32>,
    im: Vec<f32>,
    rot_re: Vec<f32>,
    rot_im: Vec<f32>,
}

/// One excitation of a bank: `impulses[k]` (N s, the force over sample start + k) drives mode i
/// with gain `gains[i]` (velocity per impulse at the microphone, 1/kg).
#[derive(Clone, Debug)]
pub struct Drive<'a> {
    pub start: usize,
    pub impulses: &'a [f32],
    pub gains: &'a [f32],
}

/// Samples processed between checks whether the bank has fallen silent.
const BLOCK: usize = 64;

impl ModalBank {
    /// A bank for `modes` at `sample_rate`. Drives' gains follow the order of `modes`.
    pub fn new(modes: impl IntoIterator<Item = Mode>, sample_rate: f64) -> Self {
        let mut bank = Self::default();
        let dt = 1.0 / sample_rate;
        for mode in modes {
            let r = (-mode.decay_rate() * dt).exp();
            let w = 2.0 * PI * mode.frequency_hz * dt;
            bank.rot_re.push((r * w.cos()) as f32);
            bank.rot_im.push((r * w.sin()) as f32);
        }
        bank.re = vec![0.0; bank.rot_re.len()];
        bank.im = vec![0.0; bank.rot_re.len()];
        bank
    }

    pub fn len(&self) -> usize {
        self.re.len()
    }

    pub fn is_empty(&self) -> bool {
        self.re.is_empty()
    }

    /// Zeroes the modes that have decayed below `floor` and returns how many lead the last one
    /// still ringing (0: all silent). Without it the fast-decaying high modes would sink into
    /// subnormal floats while the low ones still ring, and subnormal arithmetic is tens of
    /// times slower.
    fn flush(&mut self, floor: f32) -> usize {
        let mut live = 0;
        for (k, (r, i)) in self.re.iter_mut().zip(self.im.iter_mut()).enumerate() {
            if r.abs() + i.abs() < floor {
                *r = 0.0;
                *i = 0.0;
            } else {
                live = k + 1;
            }
        }
        live
    }

    /// Adds the bank's response to `drives` (sorted by start) to `out`. Modes below `floor`
    /// (velocity, m/s) are silent; while nothing drives the bank, the modes after the last one
    /// still ringing and the stretches where all are silent are skipped: the cost grows with how
    /// long each mode rings after each excitation, not with the clip's length. (Modes given
    /// lowest first, as a plate's are, die from the top: the ringing ones stay a prefix.)
    pub fn render(&mut self, drives: &[Drive], floor: f32, out: &mut [f32]) {
        self.re.fill(0.0);
        self.im.fill(0.0);
        let all = self.len();
        if all == 0 {
            return;
        }
        let mut next = 0; // first drive not yet started
        let mut active: Vec<usize> = Vec::new();
        let mut n = 0;
        // Modes [0, live) may be ringing.
        let mut live = 0;
        while n < out.len() {
            if live == 0 && active.is_empty() {
                // Jump to the next excitation.
                match drives.get(next) {
                    Some(d) if d.start < out.len() => n = n.max(d.start),
                    _ => return,
                }
            }
            let block_end = (n + BLOCK).min(out.len());
            while n < block_end {
                while let Some(d) = drives.get(next).filter(|d| d.start <= n) {
                    active.push(next);
                    next += 1;
                    debug_assert_eq!(d.gains.len(), all);
                }
                let n_modes = if active.is_empty() { live } else { all };
                let re = &mut self.re[..n_modes];
                let im = &mut self.im[..n_modes];
                // z <- p z
                for ((r, i), (a, b)) in re
                    .iter_mut()
                    .zip(im.iter_mut())
                    .zip(self.rot_re.iter().zip(&self.rot_im))
                {
                    let (r0, i0) = (*r, *i);
                    *r = a * r0 - b * i0;
                    *i = b * r0 + a * i0;
                }
                // z <- z + x
                active.retain(|&k| {
                    let d = &drives[k];
                    match d.impulses.get(n - d.start) {
                        Some(&j) => {
                            for (r, g) in re.iter_mut().zip(d.gains) {
                                *r += g * j;
                            }
                            true
                        }
                        None => false,
                    }
                });
                out[n] += sum(re);
                live = live.max(n_modes);
                n += 1;
            }
            live = self.flush(floor);
        }
    }
}

/// A sum the compiler vectorises (eight independent partial sums).
fn sum(values: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let chunks = values.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, v) in acc.iter_mut().zip(c) {
            *a += v;
        }
    }
    acc.iter().sum::<f32>() + rest.iter().sum::<f32>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_impulse_rings_as_a_decaying_cosine() {
        let fs = 44100.0;
        let mode = Mode {
            frequency_hz: 440.0,
            loss_factor: 0.01,
        };
        let mut bank = ModalBank::new([mode], fs);
        let mut out = vec![0.0f32; 4410];
        bank.render(
            &[Drive {
                start: 10,
                impulses: &[1.0],
                gains: &[2.0],
            }],
            0.0,
            &mut out,
        );
        assert!(out[..10].iter().all(|&x| x == 0.0));
        for (k, &y) in out[10..].iter().enumerate() {
            let t = k as f64 / fs;
            let expected = 2.0 * (-mode.decay_rate() * t).exp() * (2.0 * PI * 440.0 * t).cos();
            assert!(
                (f64::from(y) - expected).abs() < 1e-4,
                "{k}: {y} vs {expected}"
            );
        }
    }

    #[test]
    fn plate_modes_follow_the_analytic_formula() {
        // Plywood (textbook estimates): E 8 GPa, rho 600, nu 0.3, 12 mm.
        let kappa = plate_kappa(8e9, 0.3, 600.0, 0.012);
        let modes = plate_modes(kappa, [0.45, 0.6], 2000.0);
        assert_eq!((modes[0].0, modes[0].1), (1, 1));
        assert!((modes[0].2 - 160.8).abs() < 0.5, "{}", modes[0].2);
        assert!(modes.windows(2).all(|w| w[0].2 <= w[1].2));
        assert!(modes.iter().all(|m| m.2 <= 2000.0));
        // The group speed at 1 kHz: ~580 m/s (thin-plate theory).
        assert!((bending_group_speed(kappa, 1000.0) - 577.0).abs() < 5.0);
    }
}
