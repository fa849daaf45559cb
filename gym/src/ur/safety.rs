//! The UR's protective stop on force, as a rule both backends apply the same way: the simulator
//! to decide when its controller model stops, the emulated controller to do what the real one
//! would. The real controller estimates the external force from its joint torques and stops when
//! it stays over the limit; an impact's brief peak does not count.

use crate::ur::fault::Fault;

/// A sustained push beyond `limit_n` for at least `sustain_s` is a protective stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceLimit {
    /// The safety configuration's force limit, N (UR's default is 150 N).
    pub limit_n: f64,
    /// How long the push must last, s.
    pub sustain_s: f64,
}

/// UR's default force limit; the push must still be over it three 125 Hz ticks after the first
/// tick over it, so the fourth tick over the limit stops the program.
pub const UR_DEFAULT_FORCE_LIMIT: ForceLimit = ForceLimit {
    limit_n: 150.0,
    sustain_s: 0.024,
};

/// Watches the force, tick by tick, for a push that breaks a [`ForceLimit`].
#[derive(Clone, Debug)]
pub struct ForceMonitor {
    limit: ForceLimit,
    push_since: Option<f64>,
}

impl ForceMonitor {
    pub fn new(limit: ForceLimit) -> Self {
        Self {
            limit,
            push_since: None,
        }
    }

    /// The mean force over the controller tick that ended at `t` (s); a fault once the push has
    /// been over the limit for `sustain_s` since the first tick over it.
    pub fn tick(&mut self, t: f64, force_n: f64) -> Option<Fault> {
        if force_n > self.limit.limit_n {
            let since = *self.push_since.get_or_insert(t);
            // Within a nanosecond: tick times are sums of periods that are not exact in binary.
            (t - since >= self.limit.sustain_s - 1e-9).then_some(Fault::ProtectiveStop {
                force_n,
                limit_n: self.limit.limit_n,
            })
        } else {
            self.push_since = None;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TICK: f64 = 0.008;

    fn first_fault(forces: &[f64]) -> Option<usize> {
        let mut m = ForceMonitor::new(UR_DEFAULT_FORCE_LIMIT);
        forces
            .iter()
            .enumerate()
            .find_map(|(k, &f)| m.tick(k as f64 * TICK, f).map(|_| k))
    }

    /// Row by row: which tick stops, for a force history.
    #[test]
    fn only_a_sustained_push_over_the_limit_stops() {
        let cases: [(&[f64], Option<usize>); 5] = [
            // An impact's peak of two ticks: no stop.
            (&[0.0, 900.0, 400.0, 0.0, 0.0, 0.0], None),
            // Held over the limit: stops on the fourth tick over it (24 ms after the first).
            (&[0.0, 200.0, 200.0, 200.0, 200.0, 200.0], Some(4)),
            // At the limit is not over it.
            (&[150.0; 8], None),
            // A dip below restarts the count.
            (
                &[200.0, 200.0, 200.0, 100.0, 200.0, 200.0, 200.0, 200.0],
                Some(7),
            ),
            // Nothing.
            (&[], None),
        ];
        for (forces, expected) in cases {
            assert_eq!(first_fault(forces), expected, "{forces:?}");
        }
    }

    #[test]
    fn the_fault_says_the_force_and_the_limit() {
        let mut m = ForceMonitor::new(UR_DEFAULT_FORCE_LIMIT);
        let fault = (0..10)
            .find_map(|k| m.tick(k as f64 * TICK, 312.0))
            .unwrap();
        assert_eq!(
            fault,
            Fault::ProtectiveStop {
                force_n: 312.0,
                limit_n: 150.0
            }
        );
        assert!(fault.to_string().contains("312 N (limit 150 N)"));
    }
}
