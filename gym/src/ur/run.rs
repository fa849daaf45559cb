//! The controller model's run of a program from rest: the arm's state at every tick until the
//! program ends, or the model stops it. One definition for everything that needs the motion a
//! program makes without a simulator: the pre-flight checks, the collision check of the real
//! backend, and the emulated controller's plant without physics.

use crate::episode::JointSample;
use crate::robot::{JointVector, RobotLimits};
use crate::ur::controller::{Motion, UrController};
use crate::ur::fault::Fault;
use thiserror::Error;

/// The longest program the model follows, s: the primitives' programs last a few seconds.
pub const MAX_PROGRAM_S: f64 = 60.0;

#[derive(Clone, Copy, Debug, Error, PartialEq)]
#[error("the program has not ended after {seconds:.1} s of controller time")]
pub struct Endless {
    pub seconds: f64,
}

/// The model's run: one sample a tick from the program's start (t = 0), the arm following its
/// targets exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelRun {
    pub samples: Vec<JointSample>,
    /// When the program ended (or was stopped), s.
    pub program_end: f64,
    /// The model's own stop (a target beyond a joint's range), and the tick it came at, s.
    pub fault: Option<(f64, Fault)>,
}

/// Follows `motions` from rest at `from` with `limits`.
pub fn follow(
    limits: &RobotLimits,
    motions: impl IntoIterator<Item = Motion>,
    from: &JointVector,
) -> Result<ModelRun, Endless> {
    let mut controller = UrController::new(*limits, *from);
    controller.load(motions);
    let period = controller.period();
    let mut samples = Vec::new();
    let mut fault = None;
    let mut t = 0.0;
    loop {
        let (q, qd) = (controller.q(), controller.qd());
        samples.push(JointSample {
            t,
            q,
            qd,
            q_target: q,
            qd_target: qd,
        });
        if controller.is_idle() || fault.is_some() {
            break;
        }
        if t > MAX_PROGRAM_S {
            return Err(Endless { seconds: t });
        }
        let (_, report) = controller.tick();
        fault = report.fault.map(|f| (t, f));
        t += period;
    }
    Ok(ModelRun {
        samples,
        program_end: t,
        fault,
    })
}
