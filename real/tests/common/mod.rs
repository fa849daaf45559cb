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
    let tool = match spec.tool {
        aurl_gym::Tool::Rattle => "tools/rattle.xml",
        aurl_gym::Tool::Tambourine => "tools/tambourine.xml",
        aurl_gym::Tool::FlySwatter => "tools/fly_swatter.xml",
        aurl_gym::Tool::RopeBall => "tools/rope_ball.xml",
    };
    let cell = format!("cells/{}.xml", spec.id);
    CellCollision::load(
        &asset("ur10.urdf"),
        &asset(tool),
        &asset(&cell),
        ["ur10.urdf", tool, &cell],
        margin,
    )
    .unwrap()
}
