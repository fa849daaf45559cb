//! The motion primitives: an action vector becomes the rows of one URScript program.
//!
//! This is the one definition, used by the simulator and by the real robot. A program is
//! `speedj(row, a)` for each row, each returning once its target speed is reached, then
//! `stopj(0.8 a)`, as the authors' collection code does.

use crate::robot::JointVector;
use crate::space::SpaceError;
use crate::task::{TaskId, TaskSpec};
use serde::Serialize;

/// A `speedj(qd, a)` call without a time argument.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SpeedjRow {
    /// Target joint speeds, rad/s.
    pub qd: JointVector,
    /// Joint acceleration of the leading axis, rad/s^2.
    pub acc: f64,
}

/// A `movej(q, a, v)` call, used by resets.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Movej {
    pub q: JointVector,
    pub a: f64,
    pub v: f64,
}

/// One episode's motion: the program's rows, its final stop and the wait after it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trajectory {
    pub task: TaskId,
    /// The action this trajectory was made from.
    pub action: Vec<f64>,
    pub rows: Vec<SpeedjRow>,
    /// The deceleration of the final `stopj`, rad/s^2.
    pub stop_acc: f64,
    /// How long the collector waits after sending the program, s.
    pub wait_after: f64,
}

/// The fraction of the program's acceleration that the final `stopj` uses.
pub const STOP_ACC_FRACTION: f64 = 0.8;

/// The trajectory of `action` for `task`; the action must lie in the task's action space.
pub fn trajectory(task: &TaskSpec, action: &[f64]) -> Result<Trajectory, SpaceError> {
    task.check_action(action)?;
    let (rows, acc) = match task.id {
        TaskId::Rattling | TaskId::Shaking => {
            let (v, acc, n) = (action[0], action[1], action[2] as usize);
            let rows = (0..n)
                .map(|i| {
                    let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                    SpeedjRow {
                        qd: [0.0, 0.0, sign * v, 0.0, 0.0, 0.0],
                        acc,
                    }
                })
                .collect();
            (rows, acc)
        }
        TaskId::Swatting => {
            let (base, shoulder, acc) = (action[0], action[1], action[2]);
            (
                vec![SpeedjRow {
                    qd: [base, shoulder, 0.0, 0.0, 0.0, 0.0],
                    acc,
                }],
                acc,
            )
        }
        TaskId::StrikingHorizontal => horizontal_rows(action),
        TaskId::StrikingVertical => {
            let acc = action[6];
            let rows = vec![
                SpeedjRow {
                    qd: [action[0], 0.0, action[1], action[2], 0.0, 0.0],
                    acc,
                },
                SpeedjRow {
                    qd: [0.0, -action[3], -action[4], -action[5], 0.0, 0.0],
                    acc,
                },
            ];
            (rows, acc)
        }
    };
    Ok(Trajectory {
        task: task.id,
        action: action.to_vec(),
        rows,
        stop_acc: STOP_ACC_FRACTION * acc,
        wait_after: task.wait_after_program,
    })
}

/// Striking horizontally: shoulder, elbow and wrist 1 each swing back at full speed in row 0,
/// then ramp forward over their own number of rows (`k v / n` in row `k`) and stop. The elbow's
/// count is clamped to `max(s, w) - 1` so that it never outlasts both other joints.
fn horizontal_rows(action: &[f64]) -> (Vec<SpeedjRow>, f64) {
    let speeds = [action[0], action[1], action[2]];
    let acc = action[3];
    let (s, w) = (action[4] as usize, action[6] as usize);
    let e = (action[5] as usize).min(s.max(w) - 1);
    let counts = [s, e, w];
    let n_rows = s.max(e).max(w) + 1;
    let rows = (0..n_rows)
        .map(|k| {
            let mut qd = [0.0; 6];
            for (j, (&v, &n)) in speeds.iter().zip(&counts).enumerate() {
                qd[j + 1] = if k == 0 {
                    -v
                } else if k <= n {
                    k as f64 * v / n as f64
                } else {
                    0.0
                };
            }
            SpeedjRow { qd, acc }
        })
        .collect();
    (rows, acc)
}

impl Trajectory {
    /// The largest commanded speed of each joint over all rows, rad/s.
    pub fn peak_speeds(&self) -> JointVector {
        let mut peak = [0.0_f64; 6];
        for row in &self.rows {
            for (p, v) in peak.iter_mut().zip(row.qd) {
                *p = p.max(v.abs());
            }
        }
        peak
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(task: TaskId, action: &[f64]) -> Vec<JointVector> {
        trajectory(&task.spec(), action)
            .unwrap()
            .rows
            .iter()
            .map(|r| r.qd)
            .collect()
    }

    #[test]
    fn rattling_alternates_the_elbow() {
        let t = trajectory(&TaskId::Rattling.spec(), &[0.5, 6.0, 3.0]).unwrap();
        assert_eq!(
            t.rows.iter().map(|r| r.qd).collect::<Vec<_>>(),
            vec![
                [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
                [0.0, 0.0, -0.5, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
            ]
        );
        assert!(t.rows.iter().all(|r| r.acc == 6.0));
        assert!((t.stop_acc - 4.8).abs() < 1e-12);
        assert_eq!(t.wait_after, 4.0);
        // Integer bounds are inclusive.
        assert_eq!(rows(TaskId::Rattling, &[0.4, 4.0, 2.0]).len(), 2);
        assert_eq!(rows(TaskId::Rattling, &[1.1, 9.0, 5.0]).len(), 5);
    }

    #[test]
    fn shaking_uses_its_own_count_range() {
        assert_eq!(rows(TaskId::Shaking, &[1.0, 5.0, 7.0]).len(), 7);
        assert!(
            trajectory(&TaskId::Shaking.spec(), &[1.0, 5.0, 2.0]).is_err(),
            "n >= 3"
        );
        let r = rows(TaskId::Shaking, &[0.8, 5.0, 4.0]);
        assert_eq!(r[3], [0.0, 0.0, -0.8, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn swatting_is_one_row() {
        let t = trajectory(&TaskId::Swatting.spec(), &[-0.3, 1.4, 3.0]).unwrap();
        assert_eq!(
            t.rows,
            vec![SpeedjRow {
                qd: [-0.3, 1.4, 0.0, 0.0, 0.0, 0.0],
                acc: 3.0
            }]
        );
        assert_eq!(t.wait_after, 2.0);
    }

    #[test]
    fn horizontal_ramps_each_joint_over_its_count() {
        // s = 5, e = 4, w = 6: N = 6, 7 rows.
        let r = rows(
            TaskId::StrikingHorizontal,
            &[-0.5, 1.5, 1.2, 3.8, 5.0, 4.0, 6.0],
        );
        assert_eq!(r.len(), 7);
        assert_eq!(r[0], [0.0, 0.5, -1.5, -1.2, 0.0, 0.0]);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // Row 1: k v / n.
        assert!(
            close(r[1][1], -0.5 / 5.0) && close(r[1][2], 1.5 / 4.0) && close(r[1][3], 1.2 / 6.0)
        );
        // Row 4: the elbow reaches its full speed, the others are part-way.
        assert!(close(r[4][1], -0.4) && close(r[4][2], 1.5) && close(r[4][3], 0.8));
        // Row 5: the elbow has stopped, the shoulder is at full speed.
        assert!(close(r[5][1], -0.5) && r[5][2] == 0.0 && close(r[5][3], 1.0));
        // Row 6: only the wrist still moves.
        assert!(r[6][1] == 0.0 && r[6][2] == 0.0 && close(r[6][3], 1.2));
        assert!(r.iter().all(|q| q[0] == 0.0 && q[4] == 0.0 && q[5] == 0.0));
    }

    #[test]
    fn horizontal_clamps_the_elbow_count() {
        // e = 9 > max(s, w) - 1 = 6: clamped to 6, so N = max(5, 6, 7) = 7 and 8 rows.
        let clamped = rows(
            TaskId::StrikingHorizontal,
            &[-0.2, 1.4, 1.5, 3.6, 5.0, 9.0, 7.0],
        );
        let explicit = rows(
            TaskId::StrikingHorizontal,
            &[-0.2, 1.4, 1.5, 3.6, 5.0, 6.0, 7.0],
        );
        assert_eq!(clamped, explicit);
        assert_eq!(clamped.len(), 8);
        assert!((clamped[6][2] - 1.4).abs() < 1e-12 && clamped[7][2] == 0.0);
        // Equal counts: s = w = 10, e clamped to 9; 11 rows.
        let r = rows(
            TaskId::StrikingHorizontal,
            &[0.0, 1.3, 1.8, 4.0, 10.0, 9.0, 10.0],
        );
        assert_eq!(r.len(), 11);
        assert_eq!(
            r[0][1], 0.0,
            "a zero shoulder speed is -0.0 or 0.0, still zero"
        );
        assert!((r[9][2] - 1.3).abs() < 1e-12 && r[10][2] == 0.0);
    }

    #[test]
    fn vertical_swings_then_strikes() {
        let r = rows(
            TaskId::StrikingVertical,
            &[0.5, 0.6, 0.7, -0.3, 1.5, 1.6, 3.7],
        );
        assert_eq!(
            r,
            vec![
                [0.5, 0.0, 0.6, 0.7, 0.0, 0.0],
                [0.0, 0.3, -1.5, -1.6, 0.0, 0.0]
            ]
        );
    }

    #[test]
    fn bad_actions_are_rejected_with_the_dimension_named() {
        let spec = TaskId::Swatting.spec();
        let e = trajectory(&spec, &[0.6, 1.4, 3.0]).unwrap_err();
        assert!(e.to_string().contains("base_vel"), "{e}");
        assert!(trajectory(&spec, &[0.0, f64::INFINITY, 3.0]).is_err());
        assert!(trajectory(&spec, &[0.0, 1.4]).is_err());
        let e = trajectory(&TaskId::Rattling.spec(), &[0.5, 5.0, 2.5]).unwrap_err();
        assert!(matches!(e, SpaceError::NotInteger { .. }));
    }

    #[test]
    fn every_sampled_action_stays_within_the_robot_speed_limits() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for task in TaskId::ALL {
            let spec = task.spec();
            for _ in 0..200 {
                let t = trajectory(&spec, &spec.sample_action(&mut rng)).unwrap();
                assert!(
                    crate::UR10_CB3.speed_violation(&t.peak_speeds()).is_none(),
                    "{task}"
                );
                assert!(t.rows.iter().all(|r| r.acc <= crate::UR10_CB3.acceleration));
            }
        }
    }
}
