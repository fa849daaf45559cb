//! A model of the UR controller's joint-space motion commands at its control rate.
//!
//! Semantics follow URScript and the UR controller's documentation:
//! - `speedj(qd, a)`: every joint's target speed moves to `qd`; the joint with the largest
//!   change accelerates at `a` and the others are scaled so that all arrive together; without a
//!   time argument the command returns once the target speed is reached.
//! - `stopj(a)`: `speedj` to zero.
//! - `movej(q, a, v)`: a synchronised trapezoidal move of the leading joint (largest
//!   distance) at acceleration `a` and speed `v`, the others scaled, from rest to rest.
//!
//! Each tick (8 ms on a CB3) produces a constant-acceleration [`Segment`] that the physics steps
//! inside the tick interpolate, so that the joint servos see a smooth reference. Commanded speeds
//! are clamped to the speed limits; a target that would leave a joint's position range stops the
//! program with a protective stop, as the robot does.

use crate::primitive::{Movej, Trajectory};
use crate::robot::{JointVector, RobotLimits};
use crate::ur::fault::Fault;
use std::collections::VecDeque;

/// One command of a URScript program.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    Speedj { qd: JointVector, acc: f64 },
    Stopj { acc: f64 },
    Movej(Movej),
}

/// The program the reference collector sent for a trajectory: its rows, then `stopj`.
pub fn program(trajectory: &Trajectory) -> Vec<Motion> {
    trajectory
        .rows
        .iter()
        .map(|r| Motion::Speedj {
            qd: r.qd,
            acc: r.acc,
        })
        .chain(std::iter::once(Motion::Stopj {
            acc: trajectory.stop_acc,
        }))
        .collect()
}

/// The reference over one controller period: `q(tau) = q0 + qd0 tau + qdd tau^2 / 2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub q0: JointVector,
    pub qd0: JointVector,
    pub qdd: JointVector,
}

impl Segment {
    /// Target position and speed `tau` seconds into the period.
    pub fn at(&self, tau: f64) -> (JointVector, JointVector) {
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        for j in 0..6 {
            q[j] = self.q0[j] + self.qd0[j] * tau + 0.5 * self.qdd[j] * tau * tau;
            qd[j] = self.qd0[j] + self.qdd[j] * tau;
        }
        (q, qd)
    }
}

/// What a tick reports besides its segment.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TickReport {
    /// Index (in load order) of a command that completed at the end of this tick.
    pub finished: Option<usize>,
    /// Set when the controller stopped the program.
    pub fault: Option<Fault>,
}

#[derive(Clone, Debug)]
enum Active {
    /// Per-joint target speed and signed acceleration magnitude.
    Speed {
        target: JointVector,
        rate: JointVector,
    },
    Move {
        start: JointVector,
        delta: JointVector,
        profile: Trapezoid,
        elapsed: f64,
    },
}

/// A rest-to-rest trapezoidal profile of a path parameter s in [0, 1].
#[derive(Clone, Copy, Debug)]
struct Trapezoid {
    accel_time: f64,
    cruise_time: f64,
    /// Peak rate of s, 1/s.
    peak: f64,
}

impl Trapezoid {
    fn new(distance: f64, a: f64, v: f64) -> Self {
        if distance <= 0.0 {
            return Self {
                accel_time: 0.0,
                cruise_time: 0.0,
                peak: 0.0,
            };
        }
        let (accel_time, peak_speed) = if distance < v * v / a {
            let t = (distance / a).sqrt();
            (t, a * t)
        } else {
            (v / a, v)
        };
        let cruise_time = (distance - peak_speed * accel_time) / peak_speed;
        Self {
            accel_time,
            cruise_time: cruise_time.max(0.0),
            peak: peak_speed / distance,
        }
    }

    fn duration(&self) -> f64 {
        2.0 * self.accel_time + self.cruise_time
    }

    /// (s, ds/dt) at time t.
    fn at(&self, t: f64) -> (f64, f64) {
        let (ta, tc, p) = (self.accel_time, self.cruise_time, self.peak);
        if ta == 0.0 {
            return (1.0, 0.0);
        }
        let acc = p / ta;
        if t <= 0.0 {
            (0.0, 0.0)
        } else if t < ta {
            (0.5 * acc * t * t, acc * t)
        } else if t < ta + tc {
            (0.5 * p * ta + p * (t - ta), p)
        } else if t < 2.0 * ta + tc {
            let r = 2.0 * ta + tc - t;
            (1.0 - 0.5 * acc * r * r, acc * r)
        } else {
            (1.0, 0.0)
        }
    }
}

/// The controller's target state and program queue.
#[derive(Clone, Debug)]
pub struct UrController {
    limits: RobotLimits,
    q: JointVector,
    qd: JointVector,
    queue: VecDeque<(usize, Motion)>,
    active: Option<(usize, Active)>,
    next_index: usize,
    /// Commands whose speeds or accelerations had to be clamped to the robot's limits.
    pub clamped: usize,
}

const SPEED_EPS: f64 = 1e-12;

impl UrController {
    pub fn new(limits: RobotLimits, q: JointVector) -> Self {
        Self {
            limits,
            q,
            qd: [0.0; 6],
            queue: VecDeque::new(),
            active: None,
            next_index: 0,
            clamped: 0,
        }
    }

    pub fn period(&self) -> f64 {
        self.limits.control_period
    }

    /// Target joint positions now.
    pub fn q(&self) -> JointVector {
        self.q
    }

    /// Target joint speeds now.
    pub fn qd(&self) -> JointVector {
        self.qd
    }

    /// Appends commands to the program; returns the index of the first.
    pub fn load(&mut self, motions: impl IntoIterator<Item = Motion>) -> usize {
        let first = self.next_index;
        for m in motions {
            self.queue.push_back((self.next_index, m));
            self.next_index += 1;
        }
        first
    }

    /// No command running or queued.
    pub fn is_idle(&self) -> bool {
        self.active.is_none() && self.queue.is_empty()
    }

    fn start(&mut self, motion: Motion) -> Active {
        match motion {
            Motion::Speedj { qd, acc } => self.start_speed(qd, acc),
            Motion::Stopj { acc } => self.start_speed([0.0; 6], acc),
            Motion::Movej(Movej { q, a, v }) => {
                let a = self.clamp_acc(a);
                let v = v.clamp(
                    0.0,
                    self.limits
                        .speed
                        .iter()
                        .copied()
                        .fold(f64::INFINITY, f64::min),
                );
                let mut delta = [0.0; 6];
                for j in 0..6 {
                    delta[j] = q[j] - self.q[j];
                }
                let distance = delta.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
                Active::Move {
                    start: self.q,
                    delta,
                    profile: Trapezoid::new(distance, a, v.max(1e-9)),
                    elapsed: 0.0,
                }
            }
        }
    }

    fn clamp_acc(&mut self, acc: f64) -> f64 {
        if acc.is_nan() || acc <= 0.0 || acc > self.limits.acceleration {
            self.clamped += 1;
        }
        if acc > 0.0 {
            acc.min(self.limits.acceleration)
        } else {
            self.limits.acceleration
        }
    }

    fn start_speed(&mut self, mut target: JointVector, acc: f64) -> Active {
        let acc = self.clamp_acc(acc);
        for (j, t) in target.iter_mut().enumerate() {
            let limit = self.limits.speed[j];
            if !t.is_finite() || t.abs() > limit {
                self.clamped += 1;
                *t = if t.is_finite() {
                    t.clamp(-limit, limit)
                } else {
                    0.0
                };
            }
        }
        let change = (0..6).fold(0.0_f64, |m, j| m.max((target[j] - self.qd[j]).abs()));
        let mut rate = [0.0; 6];
        if change > 0.0 {
            let duration = change / acc;
            for j in 0..6 {
                rate[j] = (target[j] - self.qd[j]).abs() / duration;
            }
        }
        Active::Speed { target, rate }
    }

    /// Stops at once (protective stop): clears the program and holds `at` (the measured pose,
    /// where the brakes catch the arm) or the current target.
    pub fn protective_stop(&mut self, at: Option<JointVector>) {
        if let Some(q) = at {
            self.q = q;
        }
        self.queue.clear();
        self.active = None;
        self.qd = [0.0; 6];
    }

    fn fault(&mut self, why: Fault) -> TickReport {
        self.protective_stop(None);
        TickReport {
            finished: None,
            fault: Some(why),
        }
    }

    /// Advances one control period and returns the reference over it.
    pub fn tick(&mut self) -> (Segment, TickReport) {
        let dt = self.period();
        if self.active.is_none()
            && let Some((index, motion)) = self.queue.pop_front()
        {
            let active = self.start(motion);
            self.active = Some((index, active));
        }
        let (q0, qd0) = (self.q, self.qd);
        let mut report = TickReport::default();
        let mut qdd = [0.0; 6];
        let mut done = false;
        match &mut self.active {
            None => {}
            Some((_, Active::Speed { target, rate })) => {
                let mut all_reached = true;
                for j in 0..6 {
                    let remaining = target[j] - qd0[j];
                    let step = rate[j] * dt;
                    let new = if remaining.abs() <= step + SPEED_EPS {
                        target[j]
                    } else {
                        qd0[j] + step * remaining.signum()
                    };
                    all_reached &= new == target[j];
                    qdd[j] = (new - qd0[j]) / dt;
                }
                done = all_reached;
            }
            Some((
                _,
                Active::Move {
                    start,
                    delta,
                    profile,
                    elapsed,
                },
            )) => {
                *elapsed += dt;
                let (s, _) = profile.at(*elapsed);
                for j in 0..6 {
                    // The segment that lands exactly on the profile's position at the tick's end
                    // with a constant acceleration.
                    let q_end = start[j] + delta[j] * s;
                    qdd[j] = 2.0 * (q_end - q0[j] - qd0[j] * dt) / (dt * dt);
                }
                done = *elapsed >= profile.duration();
            }
        }
        let segment = Segment { q0, qd0, qdd };
        let (q_end, mut qd_end) = segment.at(dt);
        if let Some((
            _,
            Active::Move {
                profile,
                elapsed,
                delta,
                ..
            },
        )) = &self.active
        {
            let (_, rate) = profile.at(*elapsed);
            for j in 0..6 {
                qd_end[j] = delta[j] * rate;
            }
        }
        if let Some((j, v)) = self.limits.position_violation(&q_end) {
            let report = self.fault(Fault::JointLimit {
                joint: j,
                target_rad: v,
                limit_rad: self.limits.position[j],
            });
            let hold = Segment {
                q0,
                qd0: [0.0; 6],
                qdd: [0.0; 6],
            };
            return (hold, report);
        }
        self.q = q_end;
        self.qd = qd_end;
        if done {
            if let Some((index, _)) = self.active.take() {
                report.finished = Some(index);
            }
            if self.queue.is_empty() && self.qd.iter().all(|v| v.abs() < SPEED_EPS) {
                self.qd = [0.0; 6];
            }
        }
        (segment, report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::UR10_CB3;

    fn run(c: &mut UrController, max_ticks: usize) -> Vec<(usize, usize)> {
        let mut finished = Vec::new();
        for k in 0..max_ticks {
            let (_, report) = c.tick();
            if let Some(i) = report.finished {
                finished.push((i, k));
            }
            if c.is_idle() {
                break;
            }
        }
        finished
    }

    #[test]
    fn speedj_reaches_its_speed_at_the_leading_axis_acceleration() {
        let mut c = UrController::new(UR10_CB3, [0.0; 6]);
        c.load([Motion::Speedj {
            qd: [0.0, 0.0, 1.0, 0.5, 0.0, 0.0],
            acc: 5.0,
        }]);
        let finished = run(&mut c, 1000);
        // 1.0 rad/s at 5 rad/s^2 takes 0.2 s = 25 ticks of 8 ms.
        assert_eq!(finished, vec![(0, 24)]);
        assert_eq!(
            c.qd(),
            [0.0, 0.0, 1.0, 0.5, 0.0, 0.0],
            "the speed is held after speedj returns"
        );
        // Both joints ramp together: positions are v^2 / 2a for the leader, half that for wrist 1.
        assert!((c.q()[2] - 0.1).abs() < 1e-9, "{}", c.q()[2]);
        assert!((c.q()[3] - 0.05).abs() < 1e-9, "{}", c.q()[3]);
    }

    #[test]
    fn rattling_program_reverses_and_stops() {
        let spec = crate::task::TaskId::Rattling.spec();
        let t = crate::primitive::trajectory(&spec, &[0.8, 8.0, 3.0]).unwrap();
        let mut c = UrController::new(UR10_CB3, spec.home);
        c.load(program(&t));
        let finished = run(&mut c, 10_000);
        assert_eq!(finished.len(), 4, "three rows and the stop");
        // Row 0: 0.1 s (13 ticks incl. the start); reversals take 2 v / a = 0.2 s = 25 ticks; the stop
        // 0.8 / 6.4 = 0.125 s.
        let ticks: Vec<usize> = finished.iter().map(|f| f.1).collect();
        assert_eq!(ticks[1] - ticks[0], 25);
        assert_eq!(ticks[2] - ticks[1], 25);
        assert_eq!(ticks[3] - ticks[2], 16, "0.125 s rounds up to whole ticks");
        assert_eq!(c.qd(), [0.0; 6]);
        // Net elbow travel: +v^2/2a, then the reversals cancel pairwise, then the stop's v^2/2(0.8a).
        let expected = spec.home[2] + 0.8 * 0.8 / 16.0 + 0.8 * 0.8 / 12.8;
        assert!(
            (c.q()[2] - expected).abs() < 0.01,
            "{} vs {expected}",
            c.q()[2]
        );
    }

    #[test]
    fn speeds_and_accelerations_beyond_the_limits_are_clamped() {
        let mut c = UrController::new(UR10_CB3, [0.0; 6]);
        c.load([Motion::Speedj {
            qd: [5.0, 0.0, 0.0, 0.0, 0.0, f64::NAN],
            acc: 100.0,
        }]);
        run(&mut c, 1000);
        assert!((c.qd()[0] - UR10_CB3.speed[0]).abs() < 1e-12);
        assert_eq!(c.qd()[5], 0.0);
        assert_eq!(c.clamped, 3);
    }

    #[test]
    fn leaving_the_position_range_is_a_protective_stop() {
        let mut q = [0.0; 6];
        q[0] = 6.2;
        let mut c = UrController::new(UR10_CB3, q);
        c.load([
            Motion::Speedj {
                qd: [2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                acc: 10.0,
            },
            Motion::Stopj { acc: 10.0 },
        ]);
        let mut fault = None;
        for _ in 0..1000 {
            let (_, r) = c.tick();
            if r.fault.is_some() {
                fault = r.fault;
                break;
            }
        }
        assert!(
            matches!(fault, Some(Fault::JointLimit { joint: 0, .. })),
            "{fault:?}"
        );
        assert!(c.is_idle());
        assert!(c.q()[0] <= UR10_CB3.position[0]);
    }

    #[test]
    fn movej_arrives_at_rest_on_a_trapezoid() {
        let mut c = UrController::new(UR10_CB3, [0.0; 6]);
        let target = [1.0, -0.5, 0.25, 0.0, 0.0, 0.0];
        c.load([Motion::Movej(Movej {
            q: target,
            a: 1.4,
            v: 1.05,
        })]);
        let finished = run(&mut c, 10_000);
        // Leading distance 1 rad: 0.75 s accelerating and braking, 0.2024 s cruising.
        let duration: f64 = 2.0 * 1.05 / 1.4 + (1.0 - 1.05 * 1.05 / 1.4) / 1.05;
        let ticks = (duration / 0.008).ceil() as usize;
        assert_eq!(finished, vec![(0, ticks - 1)]);
        for (q, t) in c.q().iter().zip(target) {
            assert!((q - t).abs() < 1e-9);
        }
        assert!(c.qd().iter().all(|v| v.abs() < 1e-9));
    }

    #[test]
    fn segments_are_continuous() {
        let spec = crate::task::TaskId::StrikingHorizontal.spec();
        let t = crate::primitive::trajectory(&spec, &[-0.5, 1.5, 1.2, 3.8, 5.0, 4.0, 6.0]).unwrap();
        let mut c = UrController::new(UR10_CB3, spec.home);
        c.load(program(&t));
        let mut last: Option<(JointVector, JointVector)> = None;
        while !c.is_idle() {
            let (seg, _) = c.tick();
            if let Some((q, qd)) = last {
                for j in 0..6 {
                    assert!((seg.q0[j] - q[j]).abs() < 1e-12 && (seg.qd0[j] - qd[j]).abs() < 1e-9);
                }
            }
            last = Some(seg.at(c.period()));
        }
    }
}
