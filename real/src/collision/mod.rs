//! The pre-flight collision check: the arm's links (the URDF's collision shapes) and the tool's
//! rigid parts (its MJCF geoms fixed to the flange), swept along the motion the controller
//! model makes of a program, tick by tick, must keep `margin_m` from everything of the cell (its
//! MJCF: table, stand, boards, box, floor, including the parts the simulator does not collide,
//! since on the real cell they are solid). Distances are parry3d-f64's: double precision, and
//! the parry that the rapier backend builds too.
//!
//! What the tool is meant to touch (a swatter's shaft and blade, the rope ball, the beads and
//! jingles) moves on joints and is left out: striking the cell is the task. The shapes fixed to
//! the mount (the base link, on its stand) cannot move and are not checked. Between the
//! controller's ticks the path is followed in steps of at most a quarter of the margin at the
//! arm's reach, so that nothing passes through a thin board unseen.

mod model;

/// How far the farthest point of the arm and tool can be from the base, m: the UR10's reach
/// (1.3 m) and a tool. A joint step of `dq` moves no point farther than `REACH_M * dq`.
const REACH_M: f64 = 1.6;

use aurl_gym::robot::JointVector;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::shape::SharedShape;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CollisionError {
    #[error("the collision model: {0}")]
    Malformed(String),
    #[error("the collision model does not read {0}")]
    Unsupported(String),
    #[error("the collision model: {0}")]
    Scene(#[from] aurl_scene::SceneError),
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

#[derive(Clone, Debug)]
pub(crate) struct Shape {
    pub(crate) name: String,
    /// The link or body it belongs to.
    pub(crate) body: String,
    /// In its link's (arm), the flange's (tool) or the world's (cell) frame.
    pub(crate) pose: Isometry3<f64>,
    pub(crate) primitive: aurl_scene::Shape,
}

impl Shape {
    /// parry's shape and the pose that turns its axis (y in parry) onto z.
    fn parry(&self) -> (SharedShape, Isometry3<f64>) {
        let upright = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        );
        match self.primitive {
            aurl_scene::Shape::Cylinder {
                radius,
                half_length,
            } => (SharedShape::cylinder(half_length, radius), upright),
            aurl_scene::Shape::Capsule {
                radius,
                half_length,
            } => (SharedShape::capsule_y(half_length, radius), upright),
            aurl_scene::Shape::Sphere { radius } => {
                (SharedShape::ball(radius), Isometry3::identity())
            }
            aurl_scene::Shape::Box { half } => (
                SharedShape::cuboid(half[0], half[1], half[2]),
                Isometry3::identity(),
            ),
            aurl_scene::Shape::Plane => (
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
        Vector::new(t.x, t.y, t.z),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

#[derive(Clone)]
struct Posed {
    name: String,
    shape: SharedShape,
    /// The shape's pose in its frame, axis turned for parry.
    local: Isometry3<f64>,
}

/// The arm, the tool and the cell, ready to check motions against.
#[derive(Clone)]
pub struct CellCollision {
    arm: model::Arm,
    /// Per moving shape of the arm, the index of its link in the chain.
    arm_shapes: Vec<(usize, Posed)>,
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
        let arm = model::arm(&aurl_scene::urdf::parse(urdf_text, names[0])?, names[0])?;
        let tool_shapes = model::rigid_shapes(&aurl_scene::mjcf::parse(tool_text, names[1])?);
        let cell = aurl_scene::mjcf::parse(cell_text, names[2])?;
        let cell_shapes = model::rigid_shapes(&cell);
        let mount = cell
            .body("ur10_mount")
            .map(|b| cell.world_poses()[b])
            .ok_or_else(|| {
                CollisionError::Malformed(format!("{} has no body ur10_mount", names[2]))
            })?;
        // Shapes on base_link are fixed to the mount: nothing moves them.
        let mut arm_shapes = Vec::new();
        for shape in &arm.shapes {
            match arm.chain.iter().position(|j| j.child == shape.body) {
                Some(link) => arm_shapes.push((link, posed(shape))),
                None if shape.body == "base_link" => {}
                None => {
                    return Err(CollisionError::Malformed(format!(
                        "{}: link {} has collision shapes but is not on the chain from base_link to tool0",
                        names[0], shape.body
                    )));
                }
            }
        }
        if !(margin_m.is_finite() && margin_m >= 0.0) {
            return Err(CollisionError::Malformed(format!(
                "a clearance of {margin_m} m"
            )));
        }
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

    /// The model of `spec`'s robot, tool and cell, the files read by `read` (a path relative
    /// to the asset directory, `assets/ur10_urdf/`, to its text): the simulator's own files.
    pub fn for_task<E: std::fmt::Display>(
        spec: &aurl_gym::TaskSpec,
        read: impl Fn(&str) -> Result<String, E>,
        margin_m: f64,
    ) -> Result<CellCollision, CollisionError> {
        let paths = aurl_gym::Assets::scene_paths(spec);
        let mut texts = Vec::new();
        for p in &paths {
            texts.push(read(p).map_err(|e| CollisionError::Malformed(format!("{p}: {e}")))?);
        }
        Self::load(
            &texts[0],
            &texts[1],
            &texts[2],
            [&paths[0], &paths[1], &paths[2]],
            margin_m,
        )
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
                    // model::arm checked there are six.
                    pose *= Isometry3::from_parts(
                        nalgebra::Translation3::identity(),
                        UnitQuaternion::from_axis_angle(&axis, q[k]),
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
            .map(|(link, p)| (p, links[*link] * p.local))
            .chain(self.tool.iter().map(|p| (p, tool0 * p.local)))
            .collect()
    }

    /// The distance from each moving shape to each cell part at `q`; a pair parry cannot
    /// measure is an error, not a distance.
    fn distances(&self, q: &JointVector) -> Result<Vec<(String, String, f64)>, CollisionError> {
        let mut out = Vec::new();
        for (m, pose) in self.moving(q) {
            for c in &self.cell {
                let d = parry3d_f64::query::distance(
                    &to_parry(&pose),
                    m.shape.as_ref(),
                    &to_parry(&c.local),
                    c.shape.as_ref(),
                )
                .map_err(|_| {
                    CollisionError::Unsupported(format!(
                        "the distance between the {} and the cell's {}",
                        m.name, c.name
                    ))
                })?;
                out.push((m.name.clone(), c.name.clone(), d.distance));
            }
        }
        Ok(out)
    }

    /// Checks the arm along a path of `(t, q)`, the controller's ticks, and between them;
    /// returns where it came closest. A distance that is not a number is a collision.
    pub fn check_path(
        &self,
        path: impl IntoIterator<Item = (f64, JointVector)>,
    ) -> Result<Clearance, Collision> {
        let mut least = Clearance {
            distance_m: f64::INFINITY,
            moving: String::new(),
            cell: String::new(),
            t: 0.0,
        };
        let mut previous: Option<(f64, JointVector)> = None;
        for (t, q) in path {
            let steps = match previous {
                None => 1,
                Some((_, p)) => {
                    let dq = q
                        .iter()
                        .zip(&p)
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    let step = (self.margin_m / 4.0).max(1e-3);
                    ((REACH_M * dq / step).ceil() as usize).clamp(1, 1000)
                }
            };
            for k in 1..=steps {
                let (ts, qs) = match previous {
                    None => (t, q),
                    Some((tp, p)) => {
                        let f = k as f64 / steps as f64;
                        (
                            tp + f * (t - tp),
                            std::array::from_fn(|j| p[j] + f * (q[j] - p[j])),
                        )
                    }
                };
                let pairs = self.distances(&qs).map_err(|e| Collision {
                    t: ts,
                    moving: "arm".into(),
                    cell: e.to_string(),
                    distance_m: f64::NAN,
                    margin_m: self.margin_m,
                    q: qs,
                })?;
                for (moving, cell, distance) in pairs {
                    if distance.is_nan() || distance < self.margin_m {
                        return Err(Collision {
                            t: ts,
                            moving,
                            cell,
                            distance_m: distance,
                            margin_m: self.margin_m,
                            q: qs,
                        });
                    }
                    if distance < least.distance_m {
                        least = Clearance {
                            distance_m: distance,
                            moving,
                            cell,
                            t: ts,
                        };
                    }
                }
            }
            previous = Some((t, q));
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
