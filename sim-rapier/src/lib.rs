//! aurl-sim-rapier: the task scenes on rapier3d, a second physics engine beside MuJoCo.
//!
//! Everything but the physics is shared with the MuJoCo backend: the scene is read from the same
//! URDF and MJCF files by `aurl-scene` (held to MuJoCo's compiled model body by body), the arm
//! follows the same controller model (`aurl_gym::ur::run_episode`) through servos of the same
//! gains (`aurl_scene::Physics`), the reset gives the loose parts the same random state from the
//! same seed (`aurl_scene::loose`), and contacts become the same engine-neutral samples, grouped
//! by the same grouper and voiced by the same sound model. What differs is what the engines do
//! with a contact and a joint, and so what a sim-to-sim comparison measures:
//!
//! - **Contacts.** MuJoCo's are soft: `solref` gives each pair a spring and damper, and a strike
//!   lasts several milliseconds and rebounds as much as its damping ratio lets it. rapier solves
//!   velocities rigidly (a strike is over in a step) with a global softness for penetration; the
//!   pair's rebound is rapier's restitution, set from the pair's MuJoCo damping ratio as the
//!   coefficient of restitution of that spring and damper, `exp(-zeta pi / sqrt(1 - zeta^2))`.
//! - **Friction.** The larger of the two geoms' sliding coefficients, none where both are
//!   frictionless (`condim` 1: the pair's is the larger), as MuJoCo mixes them; rapier's
//!   friction cone is its own.
//! - **Joints.** Reduced coordinates in both, with the same armature, damping and springs;
//!   rapier integrates the servos as implicit motor constraints, MuJoCo as implicit actuators.
//! - **Collision filtering** is MuJoCo's rule (`contype` of one meeting `conaffinity` of the
//!   other, never within one welded group), as a physics hook.
//!
//! Bodies welded together (the tool's rigid parts and the flange) are one rapier body, their
//! masses summed, as MuJoCo's welded bodies move as one.

mod backend;
mod contacts;
mod world;

pub use aurl_gym::Assets;
pub use aurl_scene::Physics;
pub use backend::{RapierBackend, RapierConfig};

use aurl_gym::BackendFailure;
use aurl_scene::SceneError;
use aurl_sound::SoundError;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RapierError {
    #[error("the scene: {0}")]
    Scene(#[from] SceneError),
    #[error("the scene: {0}")]
    Unsupported(String),
    #[error("the simulation became unstable at t = {time:.4} s: {what}")]
    Unstable { time: f64, what: String },
    #[error("execute() needs a reset() for task {task} first")]
    NotReset { task: String },
    #[error("the trajectory is for {trajectory} but the scene was reset for {scene}")]
    WrongTask { trajectory: String, scene: String },
    #[error(transparent)]
    Sound(#[from] SoundError),
}

impl BackendFailure for RapierError {}
