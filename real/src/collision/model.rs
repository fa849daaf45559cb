//! The check's shapes from the scene description (`aurl-scene`, the readers every engine
//! uses): the arm's joint chain and collision shapes from the URDF, and the rigid shapes of the
//! tool and the cell, every geom of a body that no joint moves, from their MJCF. Bodies on
//! joints are what the task makes move or ring (beads, jingles, a swatter's shaft, the rope
//! ball): they are left out, since touching the cell is their job. The cell's and the tool's
//! visual geoms are kept: what the simulator does not collide is solid on the real cell.

use super::{CollisionError, Shape};
use aurl_scene::{JointKind, Scene};
use nalgebra::{Isometry3, Unit, Vector3};

/// One joint of the chain: its origin in the parent link and, if it moves, its axis.
#[derive(Clone, Debug)]
pub(crate) struct ChainJoint {
    pub(crate) child: String,
    pub(crate) origin: Isometry3<f64>,
    pub(crate) axis: Option<Unit<Vector3<f64>>>,
}

#[derive(Clone)]
pub(crate) struct Arm {
    /// From `base_link` out to `tool0`.
    pub(crate) chain: Vec<ChainJoint>,
    /// Each link's collision shapes, in its frame.
    pub(crate) shapes: Vec<Shape>,
}

/// The URDF's chain from `base_link` to `tool0`, with six moving joints, and its links'
/// collision shapes.
pub(crate) fn arm(robot: &Scene, file: &str) -> Result<Arm, CollisionError> {
    let malformed = |what: String| CollisionError::Malformed(format!("{file}: {what}"));
    let base = robot
        .body("base_link")
        .ok_or_else(|| malformed("no link base_link".into()))?;
    let flange = robot
        .body("tool0")
        .ok_or_else(|| malformed("no link tool0".into()))?;
    let mut chain = Vec::new();
    let mut link = flange;
    while link != base {
        let body = &robot.bodies[link];
        let axis = match body.joints.as_slice() {
            [] => None,
            [j] if j.kind == JointKind::Hinge => Some(j.axis),
            _ => {
                return Err(CollisionError::Unsupported(format!(
                    "{file}: the joint moving link {}",
                    body.name
                )));
            }
        };
        chain.push(ChainJoint {
            child: body.name.clone(),
            origin: body.pose,
            axis,
        });
        link = body.parent.filter(|&p| p != 0).ok_or_else(|| {
            malformed(format!(
                "tool0 does not descend from base_link (stopped at {})",
                body.name
            ))
        })?;
    }
    chain.reverse();
    let moving = chain.iter().filter(|j| j.axis.is_some()).count();
    if moving != 6 {
        return Err(malformed(format!(
            "the chain from base_link to tool0 has {moving} moving joints, not the UR10's 6"
        )));
    }
    // An unnamed shape is `{link}#{k}`, the link's k-th collision shape.
    let mut count = std::collections::HashMap::new();
    let shapes = robot
        .geoms
        .iter()
        .filter(|g| !g.contact.is_visual())
        .map(|geom| {
            let link = &robot.bodies[geom.body].name;
            let k = count.entry(geom.body).and_modify(|k| *k += 1).or_insert(0);
            Shape {
                name: shape_name(&geom.name, link, *k),
                body: link.clone(),
                pose: geom.pose,
                primitive: geom.shape,
            }
        })
        .collect();
    Ok(Arm { chain, shapes })
}

/// Every geom of the bodies no joint moves, posed in the file's world frame.
pub(crate) fn rigid_shapes(scene: &Scene) -> Vec<Shape> {
    let poses = scene.world_poses();
    let weld = scene.weld_roots();
    scene
        .geoms
        .iter()
        .enumerate()
        .filter(|(_, g)| weld[g.body] == 0)
        .map(|(g, geom)| {
            let body = &scene.bodies[geom.body].name;
            Shape {
                name: shape_name(&geom.name, body, g),
                body: body.clone(),
                pose: poses[geom.body] * geom.pose,
                primitive: geom.shape,
            }
        })
        .collect()
}

fn shape_name(name: &str, body: &str, index: usize) -> String {
    if name.is_empty() {
        format!("{body}#{index}")
    } else {
        name.to_string()
    }
}
