//! The pre-flight collision check: the arm's links (the URDF's collision shapes) and the tool's
//! rigid parts (its MJCF geoms fixed to the flange), swept along the motion the controller
//! model makes of a program, tick by tick, must keep `margin_m` from everything of the cell (its
//! MJCF: table, stand, boards, box, floor, including the parts the simulator does not collide,
//! since on the real cell they are solid). Distances are parry3d's.
//!
//! What the tool is meant to touch (a swatter's shaft and blade, the rope ball, the beads and
//! jingles) moves on joints and is left out: striking the cell is the task. A link and a cell
//! part already within the margin where the motion starts are how the arm is mounted (the base
//! on its stand) and are not checked against each other.

mod mjcf;
mod urdf;

use aurl_gym::robot::JointVector;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Vector};
use parry3d::shape::SharedShape;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CollisionError {
    #[error("the collision model: {0}")]
    Malformed(String),
    #[error("the collision model does not read {0}")]
    Unsupported(String),
}

/// The motion would bring `moving` within `distance_m` of the cell's `cell`.
#[derive(Clone, Debug, Error, PartialEq)]
#[error(
    "at {t:.3} s the {moving} comes within {distance_m:.3} m of the cell's {cell} (the margin is {margin_m:.3} m), joints {q:.3?}"
)]
pub struct Collision {
    pub t: f64,
    pub moving: String,
    pub cell: String,
    pub distance_m: f64,
    pub margin_m: f64,
    pub q: JointVector,
}

/// `text` without its comments. MuJoCo's and ROS's readers take a comment with `--` inside,
/// which XML forbids and roxmltree refuses; the descriptions here are read as those tools
/// read them.
pub(crate) fn without_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("<!--") {
        out.push_str(&rest[..start]);
        match rest[start + 4..].find("-->") {
            Some(end) => rest = &rest[start + 4 + end + 3..],
            None => {
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// Where a checked motion came closest to the cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Clearance {
    pub distance_m: f64,
    pub moving: String,
    pub cell: String,
    /// When, s into the motion.
    pub t: f64,
}

impl std::fmt::Display for Clearance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:.3} m between the {} and the cell's {} at {:.3} s",
            self.distance_m, self.moving, self.cell, self.t
        )
    }
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Primitive {
    /// Along the shape's z axis.
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    Capsule {
        radius: f64,
        half_length: f64,
    },
    Sphere {
        radius: f64,
    },
    Box {
        half: [f64; 3],
    },
    /// The shape's xy plane, solid below.
    Plane,
}

#[derive(Clone, Debug)]
pub(crate) struct Shape {
    pub(crate) name: String,
    /// The link or body it belongs to.
    pub(crate) body: String,
    /// In its link's (arm), the flange's (tool) or the world's (cell) frame.
    pub(crate) pose: Isometry3<f64>,
    pub(crate) primitive: Primitive,
}

impl Shape {
    /// parry's shape and the pose that turns its axis (y in parry) onto z.
    fn parry(&self) -> (SharedShape, Isometry3<f64>) {
        let upright = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        );
        let f = |x: f64| x as f32;
        match &self.primitive {
            Primitive::Cylinder {
                radius,
                half_length,
            } => (SharedShape::cylinder(f(*half_length), f(*radius)), upright),
            Primitive::Capsule {
                radius,
                half_length,
            } => (SharedShape::capsule_y(f(*half_length), f(*radius)), upright),
            Primitive::Sphere { radius } => (SharedShape::ball(f(*radius)), Isometry3::identity()),
            Primitive::Box { half } => (
                SharedShape::cuboid(f(half[0]), f(half[1]), f(half[2])),
                Isometry3::identity(),
            ),
            Primitive::Plane => (
                SharedShape::halfspace(Vector::new(0.0, 0.0, 1.0)),
                Isometry3::identity(),
            ),
        }
    }
}

fn to_parry(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        parry3d::math::Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

struct Posed {
    name: String,
    shape: SharedShape,
    /// The shape's pose in its frame, axis turned for parry.
    local: Isometry3<f64>,
}

/// The arm, the tool and the cell, ready to check motions against.
pub struct CellCollision {
    arm: urdf::Arm,
    /// Per shape of the arm, the index of its link in the chain (`None`: base_link).
    arm_shapes: Vec<(Option<usize>, Posed)>,
    tool: Vec<Posed>,
    cell: Vec<Posed>,
    /// `base_link` in the cell's world frame: where the cell mounts the robot.
    mount: Isometry3<f64>,
    pub margin_m: f64,
    names: [String; 3],
}

impl std::fmt::Debug for CellCollision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CellCollision")
            .field("files", &self.names)
            .field("margin_m", &self.margin_m)
            .finish()
    }
}

impl Clone for CellCollision {
    fn clone(&self) -> Self {
        CellCollision {
            arm: urdf::Arm {
                chain: self.arm.chain.clone(),
                shapes: self.arm.shapes.clone(),
            },
            arm_shapes: self
                .arm_shapes
                .iter()
                .map(|(i, p)| (*i, p.clone()))
                .collect(),
            tool: self.tool.clone(),
            cell: self.cell.clone(),
            mount: self.mount,
            margin_m: self.margin_m,
            names: self.names.clone(),
        }
    }
}

impl Clone for Posed {
    fn clone(&self) -> Self {
        Posed {
            name: self.name.clone(),
            shape: self.shape.clone(),
            local: self.local,
        }
    }
}

fn posed(s: &Shape) -> Posed {
    let (shape, upright) = s.parry();
    Posed {
        name: s.name.clone(),
        shape,
        local: s.pose * upright,
    }
}

impl CellCollision {
    /// The model of `urdf` (the arm) with `tool` (MJCF, at `tool0`) in `cell` (MJCF, with a body
    /// `ur10_mount` where the robot stands). The names are for messages.
    pub fn load(
        urdf_text: &str,
        tool_text: &str,
        cell_text: &str,
        names: [&str; 3],
        margin_m: f64,
    ) -> Result<CellCollision, CollisionError> {
        let arm = urdf::parse(urdf_text)?;
        let (tool_shapes, _) = mjcf::parse(tool_text, names[1])?;
        let (cell_shapes, bodies) = mjcf::parse(cell_text, names[2])?;
        let mount = *bodies.get("ur10_mount").ok_or_else(|| {
            CollisionError::Malformed(format!("{} has no body ur10_mount", names[2]))
        })?;
        let arm_shapes = arm
            .shapes
            .iter()
            .map(|s| {
                let link = arm.chain.iter().position(|j| j.child == s.body);
                (link, posed(s))
            })
            .collect();
        Ok(CellCollision {
            arm_shapes,
            tool: tool_shapes.iter().map(posed).collect(),
            cell: cell_shapes.iter().map(posed).collect(),
            arm,
            mount,
            margin_m,
            names: names.map(str::to_string),
        })
    }

    /// Each link's pose in the world at `q`, out along the chain; the last is `tool0`.
    fn links(&self, q: &JointVector) -> Vec<Isometry3<f64>> {
        let mut pose = self.mount;
        let mut k = 0;
        self.arm
            .chain
            .iter()
            .map(|j| {
                pose *= j.origin;
                if let Some(axis) = j.axis {
                    pose *= Isometry3::from_parts(
                        nalgebra::Translation3::identity(),
                        UnitQuaternion::from_axis_angle(&axis, q[k.min(5)]),
                    );
                    k += 1;
                }
                pose
            })
            .collect()
    }

    /// Every moving shape's name, parry shape and world pose at `q`.
    fn moving(&self, q: &JointVector) -> Vec<(&Posed, Isometry3<f64>)> {
        let links = self.links(q);
        let tool0 = *links.last().unwrap_or(&self.mount);
        self.arm_shapes
            .iter()
            .map(|(link, p)| (p, link.map_or(self.mount, |i| links[i]) * p.local))
            .chain(self.tool.iter().map(|p| (p, tool0 * p.local)))
            .collect()
    }

    /// The smallest distance from any moving shape to any cell part at `q`, per pair, in the
    /// order of [`Self::moving`] by the cell's.
    fn distances(&self, q: &JointVector) -> Vec<(String, String, f64)> {
        let mut out = Vec::new();
        for (m, pose) in self.moving(q) {
            for c in &self.cell {
                let d = parry3d::query::distance(
                    &to_parry(&pose),
                    m.shape.as_ref(),
                    &to_parry(&c.local),
                    c.shape.as_ref(),
                )
                .map_or(0.0, |d| f64::from(d.distance));
                out.push((m.name.clone(), c.name.clone(), d));
            }
        }
        out
    }

    /// Checks the arm at each `(t, q)` of a path; returns where it came closest.
    pub fn check_path(
        &self,
        path: impl IntoIterator<Item = (f64, JointVector)>,
    ) -> Result<Clearance, Collision> {
        let mut mounted: Option<Vec<bool>> = None;
        let mut least = Clearance {
            distance_m: f64::INFINITY,
            moving: String::new(),
            cell: String::new(),
            t: 0.0,
        };
        for (t, q) in path {
            let d = self.distances(&q);
            let skip =
                mounted.get_or_insert_with(|| d.iter().map(|p| p.2 < self.margin_m).collect());
            for ((moving, cell, distance), skip) in d.into_iter().zip(skip.iter()) {
                if *skip {
                    continue;
                }
                if distance < self.margin_m {
                    return Err(Collision {
                        t,
                        moving,
                        cell,
                        distance_m: distance,
                        margin_m: self.margin_m,
                        q,
                    });
                }
                if distance < least.distance_m {
                    least = Clearance {
                        distance_m: distance,
                        moving,
                        cell,
                        t,
                    };
                }
            }
        }
        Ok(least)
    }

    /// What a dataset records of the check.
    pub fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "files": self.names,
            "margin_m": self.margin_m,
            "moving_shapes": self.arm_shapes.len() + self.tool.len(),
            "cell_shapes": self.cell.len(),
        })
    }
}
