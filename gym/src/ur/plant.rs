//! An episode of a simulated arm: the controller model ticking at its 125 Hz over a physics
//! engine's steps, the joint log, the program's timing and the UR's force stop. One definition
//! for every engine, so that two engines given the same action and the same clock run the same
//! program the same way; the engine ([`Plant`]) only steps its physics and reports its joints.

use crate::episode::{JointLog, JointSample, Timing};
use crate::primitive::Trajectory;
use crate::robot::{JointVector, UR10_CB3};
use crate::ur::controller::{Segment, UrController, program};
use crate::ur::safety::{ForceMonitor, UR_DEFAULT_FORCE_LIMIT};

/// The range of the delay from the start of recording to the program's first command, s: the
/// script's transfer and the controller's next tick, as on the real robot.
pub const START_LATENCY_S: (f64, f64) = (0.03, 0.09);
/// How long a reset lets the scene settle at home before recording starts, s.
pub const SETTLE_S: f64 = 0.5;
/// How long everything must stay at rest before an engine stops stepping, s.
pub const STILL_SECONDS: f64 = 0.1;

/// A simulated arm with its tool and cell: what an engine does for [`run_episode`].
pub trait Plant {
    type Error;

    /// Sets the joint servos' reference for the next step.
    fn set_servo_reference(&mut self, q: &JointVector, qd: &JointVector);

    /// The arm's joint positions and speeds now.
    fn joints(&self) -> (JointVector, JointVector);

    /// One physics step from time `t`, the step's start, recording its contacts. Returns the
    /// normal force the work cell took from moving bodies in it, N (what the UR's collision
    /// detection senses).
    fn step(&mut self, t: f64) -> Result<f64, Self::Error>;

    /// Every degree of freedom of the scene at rest.
    fn is_still(&self) -> bool;

    /// Fails on a state the engine cannot go on from (not finite, the engine's own warnings).
    fn check_stable(&self) -> Result<(), Self::Error>;
}

/// The clock of one episode: the engine's steps and where the program falls on them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeClock {
    /// Physics step, s.
    pub timestep: f64,
    /// Physics steps per controller period.
    pub steps_per_tick: usize,
    /// Steps in the recording.
    pub total_steps: usize,
    /// The step of the controller's first tick (the tick phase relative to the recording).
    pub phase_steps: usize,
    /// The delay from the start of recording to the program's first command, s.
    pub latency: f64,
    /// Stop stepping once the program has ended and everything has been at rest for
    /// [`STILL_SECONDS`]; the rest of the recording is then silent.
    pub stop_when_still: bool,
}

/// Runs `trajectory` on `plant` from its present state, which the backend's reset made; the
/// joint log covers the whole recording (padded with the pose at rest where stepping stopped).
pub fn run_episode<P: Plant>(
    plant: &mut P,
    trajectory: &Trajectory,
    clock: &EpisodeClock,
) -> Result<(JointLog, Timing), P::Error> {
    let spec = trajectory.task.spec();
    let dt = clock.timestep;
    let steps_per_tick = clock.steps_per_tick;
    let (home_q, _) = plant.joints();
    let mut controller = UrController::new(UR10_CB3, home_q);
    let motions = program(trajectory);
    let n_motions = motions.len();
    let mut loaded = false;
    let mut timing = Timing {
        duration: spec.clip_seconds,
        ..Default::default()
    };
    let mut log = JointLog {
        rate_hz: 1.0 / UR10_CB3.control_period,
        samples: Vec::new(),
    };
    let mut segment = Segment {
        q0: home_q,
        qd0: [0.0; 6],
        qdd: [0.0; 6],
    };
    let mut tick_start = 0.0;
    let mut still_since: Option<f64> = None;
    let mut program_done = false;
    // The UR's collision detection: a sustained push on the work cell stops the program.
    let mut force_monitor = ForceMonitor::new(UR_DEFAULT_FORCE_LIMIT);
    let mut tick_force = 0.0;
    let mut step = 0;
    while step < clock.total_steps {
        let t = step as f64 * dt;
        if step >= clock.phase_steps && (step - clock.phase_steps).is_multiple_of(steps_per_tick) {
            // A controller tick.
            if !loaded && t >= clock.latency {
                controller.load(motions.iter().copied());
                timing.program_start = t;
                loaded = true;
            }
            let (target_q, target_qd) = (controller.q(), controller.qd());
            let (q, qd) = plant.joints();
            log.samples.push(JointSample {
                t,
                q,
                qd,
                q_target: target_q,
                qd_target: target_qd,
            });
            let (seg, report) = controller.tick();
            segment = seg;
            tick_start = t;
            if let Some(index) = report.finished {
                if index + 1 < n_motions {
                    timing.row_ends.push(t + controller.period());
                } else {
                    timing.program_end = t + controller.period();
                    program_done = true;
                }
            }
            let mut fault = report.fault;
            let mean_force = tick_force / steps_per_tick as f64;
            tick_force = 0.0;
            if loaded
                && timing.fault.is_none()
                && fault.is_none()
                && let Some(stop) = force_monitor.tick(t, mean_force)
            {
                // The arm brakes where it is, which also ends the push.
                controller.protective_stop(Some(q));
                fault = Some(stop);
            }
            if let Some(fault) = fault {
                tracing::debug!("{}: {fault}", spec.name);
                timing.program_end = t;
                timing.fault = Some(fault);
                program_done = true;
            }
            plant.check_stable()?;
        }
        let (q_ref, qd_ref) = segment.at(t - tick_start);
        plant.set_servo_reference(&q_ref, &qd_ref);
        tick_force += plant.step(t)?;
        step += 1;
        if clock.stop_when_still && program_done {
            if plant.is_still() {
                let since = *still_since.get_or_insert(t);
                if t - since >= STILL_SECONDS {
                    break;
                }
            } else {
                still_since = None;
            }
        }
    }
    plant.check_stable()?;
    // Pad the joint log to the end of the recording with the pose at rest.
    if let Some(last) = log.samples.last().copied() {
        let period = UR10_CB3.control_period;
        let mut t = last.t + period;
        while t < spec.clip_seconds {
            log.samples.push(JointSample {
                t,
                qd: [0.0; 6],
                qd_target: [0.0; 6],
                ..last
            });
            t += period;
        }
    }
    Ok((log, timing))
}
