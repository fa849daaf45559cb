//! The one interface between learning code and a robot, simulated or real.

use crate::episode::{ContactSummary, Episode};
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

    /// What a dataset records about how its episodes were made (settings, model versions,
    /// parameter hashes); JSON so that every backend says it its own way.
    fn describe(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// The episode's contacts, summarised with the backend's own idea of which bodies sound;
    /// `None` where it records no contacts (a real robot).
    fn summarize(&self, episode: &Episode) -> Option<ContactSummary> {
        let _ = episode;
        None
    }
}
