//! Scene assembly: the UR10 (URDF) with the task's tool (MJCF) at its flange, in the task's work
//! cell (MJCF), plus the joint servos and the physics options. MuJoCo's own URDF import and
//! model editing (mjSpec attach) do the assembly, so each description stays in its own format.

use crate::SimError;
use aurl_gym::Assets;
use aurl_gym::{JOINT_NAMES, TaskSpec, UR10_CB3};
use aurl_scene::ARM_BODIES;
pub use aurl_scene::Physics;
use aurl_sound::{SceneBody, SceneSite, SoundScene};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_editing::{MjtLimited, PositionConfig};
use std::sync::Once;

static LOG_HOOK: Once = Once::new();

/// Sends MuJoCo's messages to `tracing` instead of the console; an error, after which MuJoCo
/// ends the process (exit code 1), straight to stderr instead, whatever the log filter lets
/// through: else a run would end with no word of why. Called by every scene's assembly; a program that
/// uses MuJoCo on several threads calls it first, before them (MuJoCo's handler is a global).
pub fn route_mujoco_logs() {
    LOG_HOOK.call_once(|| {
        fn handler(msg: &MjLogMessage) {
            let text = msg.subject().to_string();
            if msg.level() == MjtLogLevel::mjLOG_ERROR {
                use std::io::Write;
                let function = msg.func().unwrap_or_default();
                let body = msg.body().unwrap_or_default();
                // Not eprintln!, which panics where stderr is closed (an abort, here in C's call).
                let _ = writeln!(
                    std::io::stderr(),
                    "aurl: MuJoCo stopped the process on an error: {function}{}{text}{}{body}",
                    if function.is_empty() { "" } else { ": " },
                    if body.is_empty() { "" } else { "\n" },
                );
            } else if text.contains("empty prefix") || text.starts_with("compile time") {
                // Attaching with an empty prefix only affects saving the assembled model to XML.
                tracing::trace!(target: "mujoco", "{text}");
            } else {
                tracing::warn!(target: "mujoco", "{text}");
            }
        }
        // SAFETY: called once, before this crate loads or steps any model.
        unsafe { set_log_handler(handler) };
    });
}

/// The text of the asset `relative`, or an error that names its file.
pub(crate) fn read_asset(assets: &Assets, relative: &str) -> Result<String, SimError> {
    assets.read_text(relative).map_err(|error| SimError::Asset {
        path: assets.path_of(relative),
        error,
    })
}

/// Compiles the scene of `task`.
pub fn build(task: &TaskSpec, assets: &Assets, physics: &Physics) -> Result<MjModel, SimError> {
    assemble(task, assets, physics)?
        .compile()
        .map_err(|error| SimError::Mujoco {
            what: format!("compiling the {} scene", task.name),
            error,
        })
}

/// The scene of `task` as an editable spec (compile it, or save it as MJCF to inspect it).
pub fn assemble(task: &TaskSpec, assets: &Assets, physics: &Physics) -> Result<MjSpec, SimError> {
    route_mujoco_logs();
    let spec_error = |what: &str, error: MjEditError| SimError::Mujoco {
        what: what.to_string(),
        error,
    };
    let cell_path = Assets::cell_path(task.id);
    let tool_path = Assets::tool_path(task.tool);
    let mut cell = MjSpec::from_xml_string(&read_asset(assets, &cell_path)?)
        .map_err(|e| spec_error(&cell_path, e))?;
    let mut robot = MjSpec::from_xml_string(&read_asset(assets, Assets::robot_path())?)
        .map_err(|e| spec_error(Assets::robot_path(), e))?;
    let mut tool = MjSpec::from_xml_string(&read_asset(assets, &tool_path)?)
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

/// The degrees of freedom a joint of `kind` moves in (its `qvel` entries).
pub(crate) fn joint_dofs(kind: MjtJoint) -> usize {
    match kind {
        MjtJoint::mjJNT_BALL => 3,
        MjtJoint::mjJNT_FREE => 6,
        _ => 1,
    }
}

/// The compiled scene as the sound model sees it (`aurl_sound::SoundScene`): every body by its
/// MuJoCo name and index, fixed where it is welded to the world, and every site, both at the
/// model's reference state (`qpos0`). MuJoCo's `xmat` is the row-major body-to-world rotation
/// the description asks for, and its contact positions are world positions, so the recorder's
/// events need no conversion.
pub fn sound_scene(model: &MjModel) -> SoundScene {
    let mut data = MjData::new(model);
    data.forward();
    let name = |kind, i| model.id_to_name(kind, i).unwrap_or_default().to_string();
    SoundScene {
        bodies: (0..model.nbody() as usize)
            .map(|b| SceneBody {
                name: name(MjtObjBase::mjOBJ_BODY, b),
                fixed: model.body_weldid()[b] == 0,
                position: data.xpos()[b],
                rotation: data.xmat()[b],
            })
            .collect(),
        sites: (0..model.nsite() as usize)
            .map(|s| SceneSite {
                name: name(MjtObjBase::mjOBJ_SITE, s),
                body: model.site_bodyid()[s] as usize,
                position: data.site_xpos()[s],
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Set in the environment of the process [`a_mujoco_error_is_said_on_stderr_before_mujoco_ends_the_process`]
    /// starts, which is to raise the error.
    const RAISE: &str = "AURL_TEST_MUJOCO_ERROR";

    /// The half of the test below that MuJoCo ends: nothing, unless started by it.
    #[test]
    fn raise_a_mujoco_error_when_asked() {
        if std::env::var_os(RAISE).is_some() {
            route_mujoco_logs();
            mujoco_rs::wrappers::mj_logging::log_error("the test's own error");
        }
    }

    /// MuJoCo ends the process after an error; the error is on stderr even where the log filter
    /// shows errors of nobody (no subscriber at all, here).
    #[test]
    fn a_mujoco_error_is_said_on_stderr_before_mujoco_ends_the_process() {
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "scene::tests::raise_a_mujoco_error_when_asked"])
            .args(["--nocapture", "--test-threads", "1"])
            .env(RAISE, "1")
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{said}");
        assert!(
            said.contains("aurl: MuJoCo stopped the process on an error: the test's own error"),
            "{said}"
        );
    }

    /// The URDF agrees with the controller: at random joint angles, MuJoCo's flange (`tool0`) in
    /// the URDF's `base` frame is where UR's DH kinematics put it, in position and orientation, so
    /// that the poses RTDE reports and the model's are the same poses.
    #[test]
    fn the_urdf_s_flange_is_where_the_controller_computes_it() {
        use aurl_gym::ur::{UR10_DH, flange_pose};
        use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
        let spec = aurl_gym::TaskId::Swatting.spec();
        let model = build(&spec, &Assets::Embedded, &Default::default()).unwrap();
        let mut data = MjData::new(&model);
        let id = |kind, name: &str| model.name_to_id(kind, name).unwrap();
        let (base, flange) = (
            id(MjtObjBase::mjOBJ_BODY, "base"),
            id(MjtObjBase::mjOBJ_BODY, "tool0"),
        );
        let pose = |data: &MjData<&MjModel>, body: usize| {
            let m = data.xmat()[body];
            let r = Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&m));
            (
                Vector3::from(data.xpos()[body]),
                UnitQuaternion::from_rotation_matrix(&r),
            )
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let q: [f64; 6] =
                std::array::from_fn(|_| rand::RngExt::random_range(&mut rng, -3.0..3.0));
            for (j, name) in aurl_gym::JOINT_NAMES.iter().enumerate() {
                let adr = model.jnt_qposadr()[id(MjtObjBase::mjOBJ_JOINT, name)] as usize;
                data.qpos_mut()[adr] = q[j];
            }
            data.forward();
            let ((pb, rb), (pf, rf)) = (pose(&data, base), pose(&data, flange));
            let (position, rotation) = (rb.inverse() * (pf - pb), rb.inverse() * rf);
            let dh = flange_pose(&UR10_DH, &q);
            assert!(
                (position - dh.translation.vector).norm() < 1e-6,
                "q {q:?}: the URDF puts the flange at {position:?}, the DH kinematics at {:?}",
                dh.translation.vector
            );
            assert!(
                rotation.angle_to(&dh.rotation) < 1e-6,
                "q {q:?}: the flange is turned {:.6} rad from the DH frame",
                rotation.angle_to(&dh.rotation)
            );
        }
    }
}
