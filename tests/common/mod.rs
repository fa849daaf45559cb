//! Helpers shared by the end-to-end tests.

use aurl_gym::{Episode, RobotBackend, TaskSpec, trajectory};
use aurl_sim::SimBackend;

/// Resets for `seed` and executes `action`, panicking with the task, action and seed on error.
pub fn run(backend: &mut SimBackend, spec: &TaskSpec, action: &[f64], seed: u64) -> Episode {
    backend
        .reset(spec, seed)
        .unwrap_or_else(|e| panic!("{} reset: {e}", spec.name));
    let t = trajectory(spec, action).unwrap();
    backend
        .execute(&t)
        .unwrap_or_else(|e| panic!("{} {action:?} seed {seed}: {e}", spec.name))
}
