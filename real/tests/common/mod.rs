//! What the tests of the real backend share: the project's own robot, tool and cell files.

use aurl_gym::TaskSpec;
use aurl_real::collision::CellCollision;
use std::path::PathBuf;

pub fn asset(relative: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../assets/ur10_urdf")
        .join(relative);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The collision model of `spec`'s robot, tool and cell, keeping `margin` m.
pub fn collision_model(spec: &TaskSpec, margin: f64) -> CellCollision {
    CellCollision::for_task(spec, |p| Ok::<_, String>(asset(p)), margin).unwrap()
}
