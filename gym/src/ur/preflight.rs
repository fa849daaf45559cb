//! The checks a trajectory passes before anything moves: every commanded speed and
//! acceleration within the arm's limits (the controller would clamp them silently; a client
//! that asks for more than the arm does has a bug, and is refused), and the motion the
//! controller model makes of it, tick by tick from the pose it starts at, inside every joint's
//! range and, with a workspace, the flange inside its box. The real backend runs them on every
//! program before sending it; the simulator's controller model
//! is the same one, so a trajectory that passes here moves there as it will on the arm.

use crate::primitive::Trajectory;
use crate::robot::{JointVector, RobotLimits};
use crate::ur::controller::{Motion, program};
use crate::ur::fault::Fault;
use crate::ur::kinematics::{DhJoint, flange_pose};
use crate::ur::run::{ModelRun, follow};
use thiserror::Error;

/// A box the flange must stay in, in the controller's base frame, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workspace {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Workspace {
    fn contains(&self, p: &[f64; 3]) -> bool {
        (0..3).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// Why a trajectory was refused, and where in it.
#[derive(Debug, Error, PartialEq)]
pub enum Violation {
    #[error("row {row}: joint {joint} is commanded {speed:.3} rad/s, beyond its {limit:.3} rad/s")]
    Speed {
        row: usize,
        joint: usize,
        speed: f64,
        limit: f64,
    },
    #[error(
        "row {row}: an acceleration of {acc:.3} rad/s^2, beyond the {limit:.1} rad/s^2 allowed"
    )]
    Acceleration { row: usize, acc: f64, limit: f64 },
    #[error("the final stop's deceleration of {acc:.3} rad/s^2 is not within (0, {limit:.1}]")]
    Stop { acc: f64, limit: f64 },
    #[error("{what} is not a finite number")]
    NotFinite { what: String },
    #[error(
        "at {t:.3} s into the program joint {joint} reaches {q:.3} rad, beyond its +-{limit:.3} rad"
    )]
    Position {
        t: f64,
        joint: usize,
        q: f64,
        limit: f64,
    },
    #[error(
        "at {t:.3} s into the program the flange is at {position:.3?} m, outside the workspace {min:.3?} .. {max:.3?}"
    )]
    Workspace {
        t: f64,
        position: [f64; 3],
        min: [f64; 3],
        max: [f64; 3],
    },
    #[error("at {t:.3} s into the program the controller model stopped it: {fault}")]
    Stopped { t: f64, fault: Fault },
    #[error("the program has not ended after {seconds:.1} s of controller time")]
    Endless { seconds: f64 },
}

/// What a passed trajectory does: how long the program runs and where it ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Preflight {
    pub duration_s: f64,
    pub end: JointVector,
    /// The flange's lowest and highest point over the motion, base frame, m.
    pub flange_min: [f64; 3],
    pub flange_max: [f64; 3],
    /// The controller model's run it was checked on: what a collision check sweeps.
    pub run: ModelRun,
}

/// Checks `trajectory` from `start` against `limits` and, if given, `workspace`, following the
/// controller model with the arm `dh` tick by tick.
pub fn preflight(
    trajectory: &Trajectory,
    start: &JointVector,
    limits: &RobotLimits,
    dh: &[DhJoint; 6],
    workspace: Option<&Workspace>,
) -> Result<Preflight, Violation> {
    for (row, r) in trajectory.rows.iter().enumerate() {
        for (joint, &speed) in r.qd.iter().enumerate() {
            if !speed.is_finite() {
                return Err(Violation::NotFinite {
                    what: format!("row {row}'s speed of joint {joint}"),
                });
            }
            if speed.abs() > limits.speed[joint] {
                return Err(Violation::Speed {
                    row,
                    joint,
                    speed,
                    limit: limits.speed[joint],
                });
            }
        }
        if !(r.acc.is_finite() && r.acc > 0.0 && r.acc <= limits.acceleration) {
            return Err(Violation::Acceleration {
                row,
                acc: r.acc,
                limit: limits.acceleration,
            });
        }
    }
    let stop = trajectory.stop_acc;
    if !(stop.is_finite() && stop > 0.0 && stop <= limits.acceleration) {
        return Err(Violation::Stop {
            acc: stop,
            limit: limits.acceleration,
        });
    }
    preflight_motions(&program(trajectory), start, limits, dh, workspace)
}

/// The motion checks of [`preflight`] for any program of `motions` (a reset's `movej`s, an
/// episode's rows): the controller model's run from `start`, every tick inside the joints'
/// ranges and the flange inside `workspace`, to its end.
pub fn preflight_motions(
    motions: &[Motion],
    start: &JointVector,
    limits: &RobotLimits,
    dh: &[DhJoint; 6],
    workspace: Option<&Workspace>,
) -> Result<Preflight, Violation> {
    if let Some((joint, _)) = start.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Violation::NotFinite {
            what: format!("the start pose's joint {joint}"),
        });
    }
    let run = follow(limits, motions.iter().copied(), start)
        .map_err(|e| Violation::Endless { seconds: e.seconds })?;
    let position = |q: &JointVector| {
        let p = flange_pose(dh, q).translation.vector;
        [p.x, p.y, p.z]
    };
    let first = position(start);
    let (mut lo, mut hi) = (first, first);
    let stopped_at = run.fault.as_ref().map_or(f64::INFINITY, |f| f.0);
    for s in run.samples.iter().filter(|s| s.t <= stopped_at) {
        let (t, q) = (s.t, s.q);
        if let Some((joint, &v)) = q
            .iter()
            .enumerate()
            .find(|(j, v)| v.abs() > limits.position[*j])
        {
            return Err(Violation::Position {
                t,
                joint,
                q: v,
                limit: limits.position[joint],
            });
        }
        let p = position(&q);
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
        if let Some(w) = workspace
            && !w.contains(&p)
        {
            return Err(Violation::Workspace {
                t,
                position: p,
                min: w.min,
                max: w.max,
            });
        }
    }
    if let Some((t, fault)) = run.fault.clone() {
        return Err(match fault {
            // The model's own stop: a target beyond a joint's range.
            Fault::JointLimit {
                joint,
                target_rad,
                limit_rad,
            } => Violation::Position {
                t,
                joint,
                q: target_rad,
                limit: limit_rad,
            },
            other => Violation::Stopped { t, fault: other },
        });
    }
    Ok(Preflight {
        duration_s: run.program_end,
        end: run.samples.last().map_or(*start, |s| s.q),
        flange_min: lo,
        flange_max: hi,
        run,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitive::trajectory;
    use crate::robot::UR10_CB3;
    use crate::task::TaskId;
    use crate::ur::kinematics::UR10_DH;

    fn check(task: TaskId, edit: impl Fn(&mut Trajectory)) -> Result<Preflight, Violation> {
        let spec = task.spec();
        let mut t = trajectory(&spec, &spec.action_space.center()).unwrap();
        edit(&mut t);
        preflight(&t, &spec.home, &UR10_CB3, &UR10_DH, None)
    }

    /// Every task's middle action passes from its home pose, its program lasting about as long
    /// as its rows and stop take.
    #[test]
    fn every_task_s_middle_action_passes() {
        for task in TaskId::ALL {
            let p = check(task, |_| {}).unwrap_or_else(|v| panic!("{task}: {v}"));
            assert!(p.duration_s > 0.1 && p.duration_s < 10.0, "{task}: {p:?}");
        }
    }

    /// Row by row: what is refused, and what the refusal names.
    #[test]
    fn what_is_refused() {
        let speed = check(TaskId::Swatting, |t| t.rows[0].qd[1] = 2.5).unwrap_err();
        assert_eq!(
            speed,
            Violation::Speed {
                row: 0,
                joint: 1,
                speed: 2.5,
                limit: UR10_CB3.speed[1]
            }
        );
        let acc = check(TaskId::Rattling, |t| t.rows[2].acc = 45.0).unwrap_err();
        assert!(
            matches!(acc, Violation::Acceleration { row: 2, .. }),
            "{acc}"
        );
        let stop = check(TaskId::Rattling, |t| t.stop_acc = 0.0).unwrap_err();
        assert!(matches!(stop, Violation::Stop { .. }), "{stop}");
        let nan = check(TaskId::Shaking, |t| t.rows[1].qd[2] = f64::NAN).unwrap_err();
        assert!(
            nan.to_string().contains("row 1's speed of joint 2"),
            "{nan}"
        );
    }

    /// A motion that would carry a joint past its range is refused before it starts, with the
    /// moment it would have got there.
    #[test]
    fn a_joint_driven_past_its_range_is_refused_with_when() {
        let spec = TaskId::Swatting.spec();
        let mut start = spec.home;
        start[0] = 6.2;
        let mut t = trajectory(&spec, &[0.5, 1.2, 2.5]).unwrap();
        t.rows[0].qd[1] = 0.0;
        let err = preflight(&t, &start, &UR10_CB3, &UR10_DH, None).unwrap_err();
        match err {
            Violation::Position { t, joint: 0, .. } => assert!(t > 0.1, "{t}"),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn the_flange_leaving_the_workspace_is_refused_with_where() {
        let spec = TaskId::Swatting.spec();
        let t = trajectory(&spec, &spec.action_space.center()).unwrap();
        let passed = preflight(&t, &spec.home, &UR10_CB3, &UR10_DH, None).unwrap();
        // A box that stops 5 cm above the swing's lowest point.
        let mut min = passed.flange_min;
        min[2] += 0.05;
        let w = Workspace {
            min: [min[0] - 1.0, min[1] - 1.0, min[2]],
            max: [
                passed.flange_max[0] + 1.0,
                passed.flange_max[1] + 1.0,
                passed.flange_max[2] + 1.0,
            ],
        };
        match preflight(&t, &spec.home, &UR10_CB3, &UR10_DH, Some(&w)).unwrap_err() {
            Violation::Workspace { position, .. } => assert!(position[2] < min[2]),
            other => panic!("{other}"),
        }
        // The box of the motion itself passes.
        let fits = Workspace {
            min: passed.flange_min,
            max: passed.flange_max,
        };
        assert!(preflight(&t, &spec.home, &UR10_CB3, &UR10_DH, Some(&fits)).is_ok());
    }
}
