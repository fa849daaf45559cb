//! aurl-sim: the MuJoCo backend of aurl.
//!
//! The UR10 (URDF) carries the task's tool (MJCF) in the task's work cell; the UR controller model
//! (`aurl_gym::ur`) turns the motion primitives' `speedj` rows into joint references at 125 Hz;
//! MuJoCo steps the scene; every contact is recorded and grouped into impacts and sustained
//! contacts, and the sound model ([`sound`]) turns them into contact-microphone audio.

pub mod assets;
pub mod backend;
pub mod contacts;
pub mod scene;
pub mod sound;

pub use assets::Assets;
pub use backend::{SimBackend, SimConfig};
pub use scene::Physics;
pub use sound::SoundModel;
pub use sound::params::StrikeBodies;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum SimError {
    #[error("asset {path}: {reason}")]
    Asset { path: String, reason: String },
    #[error("scene: {0}")]
    Scene(String),
    #[error("the simulation became unstable at t = {time:.4} s: {what}")]
    Unstable { time: f64, what: String },
    #[error("execute() needs a reset() for task {task} first")]
    NotReset { task: String },
    #[error("the trajectory is for task {trajectory}, the scene was reset for {scene}")]
    WrongTask { trajectory: String, scene: String },
    #[error("sound model: {0}")]
    Sound(String),
    #[error("MuJoCo: {0}")]
    Mujoco(String),
}

/// The simulator's errors are the software's, never a robot's fault: a protective stop is
/// recorded in the episode.
impl aurl_gym::BackendFailure for SimError {}
