//! Facts about the UR10 (CB3) that both backends must respect: joint order and limits.

use serde::Serialize;

/// One value per joint, in the robot's order: base, shoulder, elbow, wrist 1, wrist 2, wrist 3.
pub type JointVector = [f64; 6];

/// Joint names as they appear in `assets/ur10_urdf/ur10.urdf`, in the robot's order.
pub const JOINT_NAMES: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

/// Limits of a robot arm, per joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RobotLimits {
    /// Symmetric position limit, rad.
    pub position: JointVector,
    /// Symmetric speed limit, rad/s.
    pub speed: JointVector,
    /// Symmetric torque limit, N m.
    pub torque: JointVector,
    /// Largest joint acceleration a program may ask for, rad/s^2 (common client limit).
    pub acceleration: f64,
    /// Controller period, s (125 Hz on CB3).
    pub control_period: f64,
}

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;
const DEG: f64 = std::f64::consts::PI / 180.0;

/// The UR10 of the paper, a CB3: +-360 deg, 120 deg/s base and shoulder, 180 deg/s the others,
/// 330/330/150/56/56/56 N m, 125 Hz (UR's CB3 specifications).
pub const UR10_CB3: RobotLimits = RobotLimits {
    position: [TWO_PI; 6],
    speed: [
        120.0 * DEG,
        120.0 * DEG,
        180.0 * DEG,
        180.0 * DEG,
        180.0 * DEG,
        180.0 * DEG,
    ],
    torque: [330.0, 330.0, 150.0, 56.0, 56.0, 56.0],
    acceleration: 40.0,
    control_period: 1.0 / 125.0,
};

impl RobotLimits {
    /// The first joint whose position is outside its limit, with its value.
    pub fn position_violation(&self, q: &JointVector) -> Option<(usize, f64)> {
        q.iter()
            .enumerate()
            .find(|(j, v)| !v.is_finite() || v.abs() > self.position[*j])
            .map(|(j, v)| (j, *v))
    }

    /// The first joint whose speed is outside its limit, with its value.
    pub fn speed_violation(&self, qd: &JointVector) -> Option<(usize, f64)> {
        qd.iter()
            .enumerate()
            .find(|(j, v)| !v.is_finite() || v.abs() > self.speed[*j] + 1e-12)
            .map(|(j, v)| (j, *v))
    }
}
