//! Mass properties: MuJoCo's inertia of each primitive at uniform density, and a body's as the
//! sum of its geoms'. These are MuJoCo's formulas (a capsule is a cylinder and two hemispheres
//! whose inertia is taken about the capsule's centre), so that a body weighs and turns the same
//! in every engine built from the description.

use crate::Shape;
use nalgebra::{Isometry3, Matrix3, Vector3};
use std::f64::consts::PI;

/// A body's mass properties in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// kg
    pub mass: f64,
    /// The centre of mass, m.
    pub com: Vector3<f64>,
    /// The inertia tensor about the centre of mass, kg m^2.
    pub tensor: Matrix3<f64>,
}

impl Inertial {
    pub const ZERO: Inertial = Inertial {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        tensor: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// `mass` with the principal moments `diagonal` in the frame `frame` of the body.
    pub fn principal(mass: f64, frame: &Isometry3<f64>, diagonal: Vector3<f64>) -> Inertial {
        let r = frame.rotation.to_rotation_matrix();
        Inertial {
            mass,
            com: frame.translation.vector,
            tensor: r.matrix() * Matrix3::from_diagonal(&diagonal) * r.matrix().transpose(),
        }
    }

    /// The same mass properties seen from another frame: `frame` is this body's frame in it.
    pub fn moved(&self, frame: &Isometry3<f64>) -> Inertial {
        let r = frame.rotation.to_rotation_matrix();
        Inertial {
            mass: self.mass,
            com: frame
                .transform_point(&nalgebra::Point3::from(self.com))
                .coords,
            tensor: r.matrix() * self.tensor * r.matrix().transpose(),
        }
    }

    /// The mass properties of both together, about their common centre of mass.
    pub fn plus(&self, other: &Inertial) -> Inertial {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertial::ZERO;
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        // The parallel-axis theorem: m (|d|^2 I - d d^T) about the new centre.
        let shifted = |part: &Inertial| {
            let d = part.com - com;
            part.tensor + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * part.mass
        };
        Inertial {
            mass,
            com,
            tensor: shifted(self) + shifted(other),
        }
    }
}

/// The volume of `shape`, m^3 (a plane has none).
pub(crate) fn volume(shape: &Shape) -> f64 {
    match *shape {
        Shape::Box { half } => 8.0 * half[0] * half[1] * half[2],
        Shape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
        Shape::Capsule {
            radius,
            half_length,
        } => PI * radius * radius * (2.0 * half_length + 4.0 / 3.0 * radius),
        Shape::Cylinder {
            radius,
            half_length,
        } => PI * radius * radius * 2.0 * half_length,
        Shape::Plane => 0.0,
    }
}

/// The principal moments of `shape` with mass `mass`, about its centre, in its frame.
pub(crate) fn moments(shape: &Shape, mass: f64) -> Vector3<f64> {
    match *shape {
        Shape::Box { half } => {
            let [a, b, c] = half.map(|h| h * h);
            Vector3::new(b + c, a + c, a + b) * (mass / 3.0)
        }
        Shape::Sphere { radius } => Vector3::repeat(0.4 * mass * radius * radius),
        Shape::Cylinder {
            radius,
            half_length,
        } => {
            let (r2, h) = (radius * radius, 2.0 * half_length);
            let across = mass * (3.0 * r2 + h * h) / 12.0;
            Vector3::new(across, across, mass * r2 / 2.0)
        }
        Shape::Capsule {
            radius,
            half_length,
        } => {
            let (r, h) = (radius, 2.0 * half_length);
            // The two hemispheres' share of the volume, and so of the mass.
            let spheres = mass * 4.0 * r / (4.0 * r + 3.0 * h);
            let cylinder = mass - spheres;
            let sphere_own = 0.4 * spheres * r * r;
            let across = cylinder * (3.0 * r * r + h * h) / 12.0
                + sphere_own
                + spheres * h * (3.0 * r + 2.0 * h) / 8.0;
            Vector3::new(across, across, cylinder * r * r / 2.0 + sphere_own)
        }
        Shape::Plane => Vector3::zeros(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// A long thin capsule tends to a rod (m L^2 / 12 across) and a short one to a sphere.
    #[test]
    fn a_capsule_s_inertia_tends_to_a_rod_s_and_a_sphere_s() {
        let rod = moments(
            &Shape::Capsule {
                radius: 1e-4,
                half_length: 0.5,
            },
            2.0,
        );
        assert!((rod.x - 2.0 / 12.0).abs() < 1e-4, "{rod:?}");
        let ball = moments(
            &Shape::Capsule {
                radius: 0.1,
                half_length: 1e-9,
            },
            2.0,
        );
        assert!((ball.x - 0.4 * 2.0 * 0.01).abs() < 1e-9, "{ball:?}");
        assert!((ball.z - ball.x).abs() < 1e-9, "{ball:?}");
    }

    /// Two point-like halves of a dumbbell, 1 m apart: m d^2 / 2 across the bar, nothing along.
    #[test]
    fn the_sum_of_two_masses_follows_the_parallel_axis_theorem() {
        let half = |x: f64| {
            Inertial::principal(
                1.0,
                &Isometry3::new(Vector3::new(x, 0.0, 0.0), Vector3::zeros()),
                Vector3::zeros(),
            )
        };
        let both = half(0.5).plus(&half(-0.5));
        assert_eq!(both.mass, 2.0);
        assert!(both.com.norm() < 1e-12);
        assert!((both.tensor[(1, 1)] - 0.5).abs() < 1e-12);
        assert!((both.tensor[(2, 2)] - 0.5).abs() < 1e-12);
        assert!(both.tensor[(0, 0)].abs() < 1e-12);
        // Turning a box's frame turns its tensor: a box long along x, turned to lie along y.
        let long = Shape::Box {
            half: [1.0, 0.1, 0.1],
        };
        let turned = Inertial::principal(
            1.0,
            &Isometry3::from_parts(
                Default::default(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
            ),
            moments(&long, 1.0),
        );
        let own = moments(&long, 1.0);
        assert!((turned.tensor[(1, 1)] - own.x).abs() < 1e-12);
        assert!((turned.tensor[(0, 0)] - own.y).abs() < 1e-12);
    }
}
