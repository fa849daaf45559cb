//! The tasks' scenes as data that any physics engine can build from: the UR10 (URDF) with the
//! task's tool (MJCF) at its flange, in the task's work cell (MJCF), as one tree of bodies with
//! their joints, collision shapes, masses and sites.
//!
//! MuJoCo compiles these files itself; an engine that cannot (rapier, the pre-flight collision
//! check) reads them here instead, so that every engine simulates the same description. The
//! readers take what the project's descriptions use and MuJoCo's meaning of it (its defaults,
//! its default classes, its inertia of each primitive, its contact-filter bits), and refuse
//! anything else that would change the physics with an error naming it: an attribute ignored
//! silently would make two engines differ without a word. `tests/against_mujoco.rs` in
//! `aurl-sim` holds the readers to MuJoCo's compiled models, body by body.
//!
//! Conventions, stated once: poses are in the parent body's frame at the reference
//! configuration (every joint coordinate zero), SI units, angles in radians, quaternions
//! (w, x, y, z) only at the file boundary.

mod assemble;
mod inertia;
pub mod loose;
pub mod mjcf;
mod numbers;
mod physics;
pub mod urdf;
pub mod variation;

pub use assemble::{ARM_BODIES, assemble, read};
pub use inertia::Inertial;
pub use numbers::without_comments;
pub use physics::Physics;

use nalgebra::{Isometry3, Unit, Vector3};
use std::path::PathBuf;
use thiserror::Error;

/// A scene: bodies in tree order (every parent before its children, depth first, as MuJoCo
/// numbers them), the world first.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub bodies: Vec<Body>,
    pub geoms: Vec<Geom>,
    pub sites: Vec<Site>,
}

/// A rigid body.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Empty for a body the file leaves unnamed.
    pub name: String,
    /// `None` for the world.
    pub parent: Option<usize>,
    /// The body's frame in its parent's frame, at the reference configuration.
    pub pose: Isometry3<f64>,
    /// The joints that move it relative to its parent, in the file's order; none: welded.
    pub joints: Vec<Joint>,
    /// Its mass and inertia, from the file's `<inertial>` or from its geoms.
    pub inertial: Inertial,
}

/// What kind of motion a joint allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// A rotation about the axis.
    Hinge,
    /// A translation along the axis.
    Slide,
    /// Any rotation about the anchor.
    Ball,
}

/// A joint, in its body's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// The point it turns about, in the body's frame.
    pub anchor: Vector3<f64>,
    /// Its axis in the body's frame (unused by a ball).
    pub axis: Unit<Vector3<f64>>,
    /// Its position limits (rad or m), where it is limited.
    pub range: Option<[f64; 2]>,
    /// A spring toward the reference configuration, N m/rad or N/m.
    pub stiffness: f64,
    /// Viscous damping, N m s/rad or N s/m.
    pub damping: f64,
    /// Rotor inertia added to the joint's own, kg m^2 or kg.
    pub armature: f64,
}

/// A primitive shape, centred on its frame; capsules and cylinders lie along its z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    Box {
        half: [f64; 3],
    },
    Sphere {
        radius: f64,
    },
    Capsule {
        radius: f64,
        half_length: f64,
    },
    Cylinder {
        radius: f64,
        half_length: f64,
    },
    /// An infinite plane, its normal the frame's z.
    Plane,
}

/// A geom: a shape on a body, and how it touches others.
#[derive(Clone, Debug, PartialEq)]
pub struct Geom {
    /// Empty for a geom the file leaves unnamed.
    pub name: String,
    pub body: usize,
    /// In the body's frame.
    pub pose: Isometry3<f64>,
    pub shape: Shape,
    pub contact: ContactParams,
}

/// MuJoCo's contact parameters of a geom, kept in MuJoCo's terms: an engine maps what it can.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactParams {
    /// Two geoms touch where `contype` of either shares a bit with `conaffinity` of the other.
    pub contype: u32,
    pub conaffinity: u32,
    /// 1: frictionless; 3: sliding friction; 4 and 6 add torsional and rolling.
    pub condim: u8,
    /// Sliding, torsional and rolling friction coefficients.
    pub friction: [f64; 3],
    /// Contact stiffness and damping as (time constant, s; damping ratio).
    pub solref: [f64; 2],
    /// Constraint impedance (dmin, dmax, width, midpoint, power).
    pub solimp: [f64; 5],
}

impl ContactParams {
    /// MuJoCo's defaults.
    pub const DEFAULT: ContactParams = ContactParams {
        contype: 1,
        conaffinity: 1,
        condim: 3,
        friction: [1.0, 0.005, 0.0001],
        solref: [0.02, 1.0],
        solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
    };

    /// Whether it can touch nothing at all (a visual geom).
    pub fn is_visual(&self) -> bool {
        self.contype == 0 && self.conaffinity == 0
    }

    /// MuJoCo's contact filter: the geoms touch if either's type meets the other's affinity.
    pub fn can_touch(&self, other: &ContactParams) -> bool {
        self.contype & other.conaffinity != 0 || other.contype & self.conaffinity != 0
    }
}

/// A named point on a body (a microphone, a tip).
#[derive(Clone, Debug, PartialEq)]
pub struct Site {
    pub name: String,
    pub body: usize,
    /// In the body's frame.
    pub pose: Isometry3<f64>,
}

impl Scene {
    /// The index of the body named `name`.
    pub fn body(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// Every body's frame in the world at the reference configuration.
    pub fn world_poses(&self) -> Vec<Isometry3<f64>> {
        let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(self.bodies.len());
        for body in &self.bodies {
            let pose = match body.parent {
                Some(p) => poses[p] * body.pose,
                None => body.pose,
            };
            poses.push(pose);
        }
        poses
    }

    /// The body each body is welded to: itself if a joint moves it or it is the world, else
    /// its parent's (MuJoCo's `body_weldid`). A body welded to the world (0) is fixed.
    pub fn weld_roots(&self) -> Vec<usize> {
        let mut weld = Vec::with_capacity(self.bodies.len());
        for (b, body) in self.bodies.iter().enumerate() {
            let root = match body.parent {
                Some(p) if body.joints.is_empty() => weld[p],
                _ => b,
            };
            weld.push(root);
        }
        weld
    }
}

/// A scene description that cannot be read.
#[derive(Debug, Error)]
pub enum SceneError {
    #[error("reading {path}")]
    Read {
        path: PathBuf,
        #[source]
        error: std::io::Error,
    },
    #[error("{file}: {error}")]
    Xml {
        file: String,
        #[source]
        error: roxmltree::Error,
    },
    #[error("{file}: {what}")]
    Malformed { file: String, what: String },
    #[error("{file}: {what}, which the scene reader does not take")]
    Unsupported { file: String, what: String },
}
