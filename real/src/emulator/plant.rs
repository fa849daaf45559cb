//! What moves behind the emulated controller: a [`Plant`] turns a program into the arm's state
//! at the controller's rate and what the microphones hear. The twin's plant is the MuJoCo
//! simulator (in the `aurl` command, since this crate must not depend on it); [`ModelPlant`]
//! is the controller model alone, silent, for tests of the protocol paths that need no physics.

use aurl_gym::JointSample;
use aurl_gym::robot::{JointVector, RobotLimits};
use aurl_gym::ur::{Fault, Program, UrController};

/// One program as the plant ran it.
#[derive(Clone, Debug, Default)]
pub struct PlantRun {
    /// The arm at the controller's rate; `t` counts from the recording's start.
    pub joints: Vec<JointSample>,
    /// The microphones from the recording's start, one vector per channel, all of a length
    /// (empty: a silent plant).
    pub audio: Vec<Vec<f32>>,
    /// When the program's first motion began, and when its final stop completed, s of the
    /// recording.
    pub program_start: f64,
    pub program_end: f64,
    /// Where the plant's own controller model stopped the program (the simulator's protective
    /// stop on force), at `program_end`.
    pub fault: Option<Fault>,
}

/// The physics behind an emulated controller. It lives on a thread of its own, so it need not
/// be `Send` (a MuJoCo model is not).
pub trait Plant {
    fn sample_rate(&self) -> u32;
    fn channel_names(&self) -> Vec<String>;
    /// Runs `program` from rest at `from`. An error is the plant's refusal, in words: the
    /// controller reports it and runs nothing.
    fn run(&mut self, program: &Program, from: &JointVector) -> Result<PlantRun, String>;
}

/// The controller model alone: the arm follows its targets exactly, the microphones hear
/// silence.
pub struct ModelPlant {
    pub limits: RobotLimits,
    pub sample_rate: u32,
    pub channels: Vec<String>,
}

/// The longest program the model follows, s.
const MAX_PROGRAM_S: f64 = 60.0;

impl Plant for ModelPlant {
    fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    fn channel_names(&self) -> Vec<String> {
        self.channels.clone()
    }

    fn run(&mut self, program: &Program, from: &JointVector) -> Result<PlantRun, String> {
        let run = follow(&self.limits, program, from)?;
        let frames =
            (run.joints.last().map_or(0.0, |s| s.t) * f64::from(self.sample_rate)) as usize + 1;
        Ok(PlantRun {
            audio: vec![vec![0.0; frames]; self.channels.len()],
            ..run
        })
    }
}

/// The controller model's motion for `program` from `from`: one sample a tick from the program's
/// start (t = 0) until it ends, then a tick at rest. A joint-limit stop ends it with its fault.
pub fn follow(
    limits: &RobotLimits,
    program: &Program,
    from: &JointVector,
) -> Result<PlantRun, String> {
    let mut controller = UrController::new(*limits, *from);
    controller.load(program.motions.iter().copied());
    let period = controller.period();
    let mut joints = Vec::new();
    let mut fault = None;
    let mut t = 0.0;
    loop {
        let (q, qd) = (controller.q(), controller.qd());
        joints.push(JointSample {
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
            return Err(format!(
                "the program has not ended after {MAX_PROGRAM_S} s of controller time"
            ));
        }
        let (_, report) = controller.tick();
        fault = report.fault;
        t += period;
    }
    Ok(PlantRun {
        program_end: t,
        joints,
        audio: Vec::new(),
        program_start: 0.0,
        fault,
    })
}
