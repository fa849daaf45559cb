//! The learning rate BYOL pretrains with: linear warm-up to the peak over the first epochs,
//! then a half cosine to zero over the rest, evaluated per step. burn's cosine scheduler refuses
//! an initial rate above 1, which LARS's `base x batch / 256` exceeds at the paper's batch of
//! 1 024 (0.8): a formula this short is kept here.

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
            return self.peak * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let rest = self.total_steps.saturating_sub(self.warmup_steps).max(1);
        let done = (step - self.warmup_steps).min(rest) as f64 / rest as f64;
        self.peak * 0.5 * (1.0 + (std::f64::consts::PI * done).cos())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warms_up_linearly_then_falls_on_a_half_cosine_to_zero() {
        let s = WarmupCosine::paper(1024, 5, 1000);
        assert!((s.peak - 0.8).abs() < 1e-12);
        assert_eq!(s.warmup_steps, 50);
        assert!((s.at(0) - 0.8 / 50.0).abs() < 1e-12);
        assert!((s.at(49) - 0.8).abs() < 1e-12);
        assert!((s.at(50) - 0.8).abs() < 1e-12);
        let middle = 50 + (5000 - 50) / 2;
        assert!((s.at(middle) - 0.4).abs() < 1e-3);
        assert!(s.at(4999) < 1e-6);
        assert_eq!(s.at(10_000), 0.0);
        for k in 50..4999 {
            assert!(s.at(k + 1) <= s.at(k));
        }
    }
}
