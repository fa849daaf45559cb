//! The tools' loose parts, the parts that ring, rattle or swing on their joints, and how a
//! reset gives them their random initial state and lets them settle. One definition for every
//! engine, so that one seed starts both engines' episodes from the same state.
//!
//! Settling time constants: jingles rest on their stops within 3 mm (10 ms); the swatter's first
//! bending mode is near 4 Hz (omega 26 rad/s: 20 ms); the rope-ball pendulum's is
//! sqrt(g / 0.3 m) = 5.7 rad/s (90 ms). Beads have no spring to swing on: they come to rest by
//! sliding down the shell's gently tilted floor (0.5 m/s^2 at home) and packing against the
//! walls and each other, which damping would only slow (at 10 ms they crept 2 mm in the whole
//! settle and slid on once released, striking before the program started). So they are not
//! damped, but the settle lasts until they are still.

/// How a reset treats one loose joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LooseJoint {
    /// The amplitude of its random initial offset (m for a slide, rad for a hinge), drawn
    /// uniformly in +-amplitude; `None`: it starts at its reference.
    pub offset: Option<f64>,
    /// The time constant, s, at which a reset's settling takes its speed away; `None`: undamped.
    pub settle_time_constant: Option<f64>,
    /// The rope's first joint: a reset turns it so that the rope hangs along gravity.
    pub hangs_rope: bool,
}

/// The joint `joint` of body `body`, if it is a loose part's.
pub fn loose_joint(joint: &str, body: &str) -> Option<LooseJoint> {
    let part = |offset, tau| LooseJoint {
        offset,
        settle_time_constant: tau,
        hangs_rope: false,
    };
    if body.starts_with("rattle_bead") {
        Some(part(Some(0.004), None))
    } else if body.starts_with("tambourine_jingle") {
        Some(part(Some(0.0005), Some(0.01)))
    } else if joint.starts_with("swatter_bend") {
        Some(part(Some(0.0005), Some(0.02)))
    } else if joint.starts_with("rope_j") {
        Some(LooseJoint {
            hangs_rope: joint == "rope_j0",
            ..part(None, Some(0.09))
        })
    } else {
        None
    }
}

/// A uniform rope tilt at reset, rad about x and y: the rope never hangs quite plumb.
pub const ROPE_TILT: f64 = 0.02;

/// How long before the end of a reset's settling its extra damping of the loose parts is
/// released, s. The real robot's reset waits 1-3 s at home (the authors' collection code)
/// before the next program, and what hangs or lies loose in the tool has come to rest by then;
/// simulating those seconds would cost as much as the episode, so the loose parts are settled
/// for the configured settle time with about critical damping added, then released. Without
/// it the swatter's shaft (its own damping ratio is 0.02) still swung when an episode started,
/// so the start latency moved its strike by milliseconds and its level by up to 7 dB.
pub const SETTLE_RELEASE_S: f64 = 0.1;
/// The longest a reset settles, s: past the settle time it goes on until every settled loose
/// part has been still for `aurl_gym::ur::STILL_SECONDS`, but no longer than this.
pub const SETTLE_MAX_S: f64 = 2.0;
/// Largest speed of any degree of freedom still counted as at rest, rad/s or m/s.
pub const STILL_SPEED: f64 = 2e-3;

/// What a reset's settling asks of an engine, its loose degrees of freedom by the engine's
/// own index.
pub trait Settling {
    /// Multiplies the speed of degree of freedom `dof` by `factor`.
    fn scale_speed(&mut self, dof: usize, factor: f64);
    /// The speed of degree of freedom `dof`, rad/s or m/s.
    fn speed(&self, dof: usize) -> f64;
    /// One physics step, the servos holding home.
    fn settle_step(&mut self);
}

/// A reset's settling, the same in every engine, in two phases over the loose degrees of
/// freedom `dofs`. Damped: those with a time constant have it taken out of their speed each
/// step, for at least `settle_s` less [`SETTLE_RELEASE_S`], and on until every damped one has
/// been still for `aurl_gym::ur::STILL_SECONDS`. Released: [`SETTLE_RELEASE_S`] more without
/// the damping, then on until every loose one has been still as long. All within
/// [`SETTLE_MAX_S`] (or `settle_s`, if longer).
///
/// The damped phase ends on stillness, not at a fixed time, because the damping only takes
/// speed away: the swatter's shaft, which sags under gravity from its straight reference, and
/// the rope, hung at its random tilt, creep toward rest for longer than the settle time.
/// Released while still creeping, they swung on and were never still by the limit, so every
/// such reset ran the whole 2 s and its episode started with the part swinging.
pub fn settle(scene: &mut impl Settling, dofs: &[(usize, Option<f64>)], settle_s: f64, dt: f64) {
    let steps_of = |seconds: f64| (seconds / dt).round() as usize;
    let (steps, most) = (steps_of(settle_s), steps_of(SETTLE_MAX_S.max(settle_s)));
    let (still_steps, release) = (
        steps_of(aurl_gym::ur::STILL_SECONDS),
        steps_of(SETTLE_RELEASE_S),
    );
    let still = |scene: &mut _, damped_only: bool| {
        dofs.iter()
            .filter(|(_, tau)| !damped_only || tau.is_some())
            .all(|&(dof, _)| Settling::speed(scene, dof).abs() < STILL_SPEED)
    };
    // Consecutive still steps: one more, or none again.
    let counted = |count: usize, still: bool| if still { count + 1 } else { 0 };
    // Steps each phase has been still for, and the step the damping was released at.
    let (mut damped_still, mut still_for) = (0, 0);
    let mut released: Option<usize> = None;
    for step in 0..most {
        if released.is_none() {
            for &(dof, tau) in dofs {
                if let Some(tau) = tau {
                    scene.scale_speed(dof, (-dt / tau).exp());
                }
            }
        }
        scene.settle_step();
        let done = step + 1;
        match released {
            None => {
                damped_still = counted(damped_still, still(scene, true));
                let quiet = done + release >= steps && damped_still >= still_steps;
                if quiet || done + release >= most {
                    released = Some(done);
                }
            }
            Some(at) => {
                still_for = counted(still_for, still(scene, false));
                if done >= steps && done >= at + release && still_for >= still_steps {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Loose degrees of freedom as damped springs, each a mass on a spring of natural frequency
    /// `omega` (rad/s) with its own damping ratio `zeta`, at rest at `rest`, stepped by
    /// semi-implicit Euler: what a reset's settling sees of a swatter's shaft or a jingle.
    struct Springs {
        dt: f64,
        /// Position, speed, omega, zeta, rest.
        parts: Vec<[f64; 5]>,
        steps: usize,
        scaled: Vec<usize>,
    }

    impl Springs {
        fn new(parts: &[[f64; 5]]) -> Self {
            Self {
                dt: DT,
                parts: parts.to_vec(),
                steps: 0,
                scaled: vec![0; parts.len()],
            }
        }
    }

    impl Settling for Springs {
        fn scale_speed(&mut self, dof: usize, factor: f64) {
            self.parts[dof][1] *= factor;
            self.scaled[dof] += 1;
        }
        fn speed(&self, dof: usize) -> f64 {
            self.parts[dof][1]
        }
        fn settle_step(&mut self) {
            for [x, v, omega, zeta, rest] in &mut self.parts {
                *v += (-*omega * *omega * (*x - *rest) - 2.0 * *zeta * *omega * *v) * self.dt;
                *x += *v * self.dt;
            }
            self.steps += 1;
        }
    }

    const DT: f64 = 0.002;

    #[test]
    fn settling_lasts_until_the_loose_parts_are_still() {
        // (what, the part [x, v, omega, zeta, rest], its settle time constant, settle steps,
        // whether it ends still)
        let rows = [
            (
                "a part at rest settles for the settle time",
                [0.0, 0.0, 26.0, 0.02, 0.0],
                Some(0.02),
                250,
                true,
            ),
            (
                "an undamped part at rest (a bead) too",
                [0.0, 0.0, 26.0, 0.0, 0.0],
                None,
                250,
                true,
            ),
            (
                // Released at 0.4 s it would still be creeping toward its rest: the swatter's
                // shaft, sagging from its reference.
                "a sagging part is damped until still, released, and ends at rest",
                [0.0, 0.0, 20.0, 0.02, 0.03],
                Some(0.02),
                356,
                true,
            ),
            (
                "a part that never calms ends at the limit",
                [0.01, 0.0, 26.0, 0.0, 0.0],
                None,
                1000,
                false,
            ),
        ];
        for (what, part, tau, steps, still) in rows {
            let mut scene = Springs::new(&[part]);
            settle(&mut scene, &[(0, tau)], 0.5, DT);
            assert_eq!(scene.steps, steps, "{what}");
            let [x, v, _, _, rest] = scene.parts[0];
            assert_eq!(v.abs() < STILL_SPEED, still, "{what}: {:?}", scene.parts);
            if tau.is_none() {
                assert_eq!(
                    scene.scaled[0], 0,
                    "{what}: an undamped part is never damped"
                );
            }
            if still {
                assert!(
                    (x - rest).abs() < 1e-3,
                    "{what}: {x} against its rest {rest}"
                );
            }
        }
    }
}
