//! The learning rate BYOL pretrains with, as the reference code defines it: from 0, linear
//! warm-up to the peak over the first 10 epochs, then a half cosine from the peak down to a
//! thousandth of it over the rest, per step. (The reference code steps it with the epoch index
//! where it expects a step count, so its short runs only warm up; here it is stepped per step.)
//! burn's cosine scheduler refuses an initial rate above 1, which LARS's `base x batch / 256`
//! passes at batches above 1 280: a formula this short is kept here.

/// Where the cosine ends, as a fraction of the peak.
pub const END_FRACTION: f64 = 0.001;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WarmupCosine {
    /// The rate at the end of the warm-up.
    pub peak: f64,
    pub warmup_steps: usize,
    pub total_steps: usize,
}

impl WarmupCosine {
    /// The paper's: `base x batch / 256` (base 0.2), 10 warm-up epochs.
    pub fn paper(batch: usize, steps_per_epoch: usize, epochs: usize) -> Self {
        WarmupCosine {
            peak: 0.2 * batch as f64 / 256.0,
            warmup_steps: 10 * steps_per_epoch,
            total_steps: epochs * steps_per_epoch,
        }
    }

    /// The rate of step `step` (0 the first).
    pub fn at(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return self.peak * step as f64 / self.warmup_steps as f64;
        }
        let rest = self.total_steps.saturating_sub(self.warmup_steps).max(1);
        let done = (step - self.warmup_steps).min(rest) as f64 / rest as f64;
        let q = 0.5 * (1.0 + (std::f64::consts::PI * done).cos());
        self.peak * q + self.peak * END_FRACTION * (1.0 - q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warms_up_from_zero_then_falls_on_a_half_cosine_to_a_thousandth() {
        let s = WarmupCosine::paper(1024, 5, 1000);
        assert!((s.peak - 0.8).abs() < 1e-12);
        assert_eq!(s.warmup_steps, 50);
        assert_eq!(s.at(0), 0.0);
        assert!((s.at(25) - 0.4).abs() < 1e-12);
        assert!((s.at(50) - 0.8).abs() < 1e-12);
        let middle = 50 + (5000 - 50) / 2;
        assert!((s.at(middle) - 0.5 * (0.8 + 0.0008)).abs() < 1e-3);
        assert!((s.at(4999) - 0.0008).abs() < 1e-6);
        assert!((s.at(10_000) - 0.0008).abs() < 1e-12);
        for k in 50..4999 {
            assert!(s.at(k + 1) <= s.at(k));
        }
    }
}
