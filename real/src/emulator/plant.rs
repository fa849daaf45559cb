//! What moves behind the emulated controller: a [`Plant`] turns a program into the arm's state
//! at the controller's rate and what the microphones hear. The twin's plant is the MuJoCo
//! simulator (in the `aurl` command, since this crate must not depend on it); [`ModelPlant`]
//! is the controller model alone, silent, for tests of the protocol paths that need no physics.

use aurl_gym::JointSample;
use aurl_gym::robot::{JointVector, RobotLimits};
use aurl_gym::ur::{Fault, ModelRun, Program, follow};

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

impl Plant for ModelPlant {
    fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    fn channel_names(&self) -> Vec<String> {
        self.channels.clone()
    }

    fn run(&mut self, program: &Program, from: &JointVector) -> Result<PlantRun, String> {
        let run = follow(&self.limits, program.motions.iter().copied(), from)
            .map_err(|e| e.to_string())?;
        let frames = (run.program_end * f64::from(self.sample_rate)) as usize + 1;
        Ok(PlantRun {
            audio: vec![vec![0.0; frames]; self.channels.len()],
            ..PlantRun::from(run)
        })
    }
}

impl From<ModelRun> for PlantRun {
    /// The model's run as a plant's, silent, its program starting at once.
    fn from(run: ModelRun) -> Self {
        PlantRun {
            joints: run.samples,
            audio: Vec::new(),
            program_start: 0.0,
            program_end: run.program_end,
            fault: run.fault.map(|(_, f)| f),
        }
    }
}
