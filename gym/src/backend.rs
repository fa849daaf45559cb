//! The one interface between learning code and a robot, simulated or real.

use crate::episode::Episode;
use crate::primitive::Trajectory;
use crate::task::TaskSpec;

/// A robot that can be reset for a task and made to execute a trajectory while its microphones
/// record. The simulator and the real UR10 implement it; collection, training and evaluation
/// use only this.
pub trait RobotBackend {
    type Error: std::error::Error + Send + Sync + 'static;

    /// A short name for datasets and logs ("mujoco", "ur10-rtde").
    fn name(&self) -> &str;

    /// Brings the scene to the task's home pose, ready for an episode. `seed` fixes everything
    /// random about the episode that follows (initial state of loose parts, timing jitter,
    /// sensor noise), so that the same seed gives the same episode.
    fn reset(&mut self, task: &TaskSpec, seed: u64) -> Result<(), Self::Error>;

    /// Runs the trajectory from the pose of the last reset and records the episode.
    fn execute(&mut self, trajectory: &Trajectory) -> Result<Episode, Self::Error>;
}
