//! Scene assembly: the UR10 (URDF) with the task's tool (MJCF) at its flange, in the task's work
//! cell (MJCF), plus the joint servos and the physics options. MuJoCo's own URDF import and
//! model editing (mjSpec attach) do the assembly, so each description stays in its own format.

use crate::SimError;
use crate::assets::Assets;
use aurl_gym::{JOINT_NAMES, TaskSpec, UR10_CB3};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_editing::{MjtLimited, PositionConfig};
use std::sync::Once;

/// Physics settings shared by every scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Physics {
    /// Physics step, s; a divisor of the 8 ms controller period.
    pub timestep: f64,
    /// Joint servo stiffness per joint, N m/rad: the UR's position loop, stiff enough that the
    /// tracking error stays below about a milliradian at the paper's accelerations.
    pub servo_kp: [f64; 6],
    /// Joint servo damping per joint, N m s/rad (MuJoCo integrates it implicitly).
    pub servo_kv: [f64; 6],
    /// Reflected rotor inertia of each joint's harmonic drive, kg m^2.
    pub armature: [f64; 6],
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

/// Bodies of the arm; the controller compensates their weight, as the UR's does.
const ARM_BODIES: [&str; 7] = [
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
    "tool0",
];

static LOG_HOOK: Once = Once::new();

/// Sends MuJoCo's messages to `tracing` instead of the console.
fn route_mujoco_logs() {
    LOG_HOOK.call_once(|| {
        fn handler(msg: &MjLogMessage) {
            let text = msg.subject().to_string();
            // Attaching with an empty prefix only affects saving the assembled model to XML.
            if text.contains("empty prefix") || text.starts_with("compile time") {
                tracing::trace!(target: "mujoco", "{text}");
            } else {
                tracing::warn!(target: "mujoco", "{text}");
            }
        }
        // SAFETY: called once, before this crate loads or steps any model.
        unsafe { set_log_handler(handler) };
    });
}

/// Compiles the scene of `task`.
pub fn build(task: &TaskSpec, assets: &Assets, physics: &Physics) -> Result<MjModel, SimError> {
    assemble(task, assets, physics)?
        .compile()
        .map_err(|e| SimError::Scene(format!("compiling the {} scene: {e}", task.name)))
}

/// The scene of `task` as an editable spec (compile it, or save it as MJCF to inspect it).
pub fn assemble(task: &TaskSpec, assets: &Assets, physics: &Physics) -> Result<MjSpec, SimError> {
    route_mujoco_logs();
    let spec_error = |what: &str, e: MjEditError| SimError::Scene(format!("{what}: {e}"));
    let cell_path = Assets::cell_path(task.id);
    let tool_path = Assets::tool_path(task.tool);
    let mut cell = MjSpec::from_xml_string(&assets.read(&cell_path)?)
        .map_err(|e| spec_error(&cell_path, e))?;
    let mut robot = MjSpec::from_xml_string(&assets.read(Assets::robot_path())?)
        .map_err(|e| spec_error(Assets::robot_path(), e))?;
    let mut tool = MjSpec::from_xml_string(&assets.read(&tool_path)?)
        .map_err(|e| spec_error(&tool_path, e))?;

    // URDF has no collision filtering: the arm's collision geoms touch the work cell (class 1)
    // and nothing else, as the tools' parts do.
    for geom in robot.geom_iter_mut() {
        if geom.contype() != 0 || geom.conaffinity() != 0 {
            geom.set_contype(0);
            geom.set_conaffinity(1);
        }
    }
    robot
        .body_mut("tool0")
        .ok_or_else(|| SimError::Scene("ur10.urdf has no tool0 link".into()))?
        .attach_by_deep_copy(&mut tool, "", "")
        .map_err(|e| spec_error("attaching the tool at tool0", e))?;
    cell.body_mut("ur10_mount")
        .ok_or_else(|| SimError::Scene(format!("{cell_path} has no body 'ur10_mount'")))?
        .attach_by_deep_copy(&mut robot, "", "")
        .map_err(|e| spec_error("attaching the robot", e))?;

    {
        let option = cell.option_mut();
        option.timestep = physics.timestep;
        option.integrator = MjtIntegrator::mjINT_IMPLICITFAST as i32;
        option.cone = MjtCone::mjCONE_PYRAMIDAL as i32;
        option.solver = MjtSolver::mjSOL_NEWTON as i32;
        option.iterations = 30;
        option.ls_iterations = 10;
        // Loose parts (beads, jingles) hang from the same rigid body as the walls they hit, which
        // MuJoCo's parent filter would exclude; collision bits keep every other pair apart.
        option.disableflags |= MjtDisableBit::mjDSBL_FILTERPARENT as i32;
    }

    for (j, name) in JOINT_NAMES.iter().enumerate() {
        let joint = cell
            .joint_mut(name)
            .ok_or_else(|| SimError::Scene(format!("ur10.urdf has no joint {name}")))?;
        joint.set_armature(physics.armature[j]);
        joint.set_actfrclimited(MjtLimited::mjLIMITED_TRUE);
        *joint.actfrcrange_mut() = [-UR10_CB3.torque[j], UR10_CB3.torque[j]];
    }
    for body in ARM_BODIES {
        if let Some(b) = cell.body_mut(body) {
            b.set_gravcomp(1.0);
        }
    }
    for (j, name) in JOINT_NAMES.iter().enumerate() {
        let position = cell.add_actuator().with_trntype(MjtTrn::mjTRN_JOINT);
        position.set_target(name);
        position
            .set_name(&format!("servo_q_{name}"))
            .map_err(|e| spec_error("actuator", e))?;
        position
            .set_to_position(PositionConfig {
                kp: physics.servo_kp[j],
                ..Default::default()
            })
            .map_err(|e| spec_error("position servo", e))?;
        let velocity = cell.add_actuator().with_trntype(MjtTrn::mjTRN_JOINT);
        velocity.set_target(name);
        velocity
            .set_name(&format!("servo_qd_{name}"))
            .map_err(|e| spec_error("actuator", e))?;
        velocity.set_to_velocity(physics.servo_kv[j]);
    }
    Ok(cell)
}
