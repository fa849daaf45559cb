//! The arm's servo model and the physics step, shared by every engine: the same gains on the
//! same joints, so that two engines track the controller's references alike.

/// Physics settings shared by every scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Physics {
    /// Physics step, s; a divisor of the 8 ms controller period.
    pub timestep: f64,
    /// Joint servo stiffness per joint, N m/rad: the UR's position loop, stiff enough that the
    /// tracking error stays below about a milliradian at the paper's accelerations.
    pub servo_kp: [f64; 6],
    /// Joint servo damping per joint, N m s/rad (both engines integrate it implicitly).
    pub servo_kv: [f64; 6],
    /// Reflected rotor inertia of each joint's harmonic drive, kg m^2.
    pub armature: [f64; 6],
}

impl Physics {
    /// What a dataset records of the settings.
    pub fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "timestep_s": self.timestep,
            "servo_kp": self.servo_kp,
            "servo_kv": self.servo_kv,
            "armature": self.armature,
        })
    }
}

impl Default for Physics {
    fn default() -> Self {
        Self {
            timestep: 0.002,
            servo_kp: [40_000.0, 40_000.0, 15_000.0, 3_000.0, 3_000.0, 1_500.0],
            servo_kv: [1_500.0, 1_500.0, 500.0, 60.0, 60.0, 30.0],
            armature: [2.0, 2.0, 1.0, 0.2, 0.2, 0.2],
        }
    }
}
