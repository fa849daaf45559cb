//! The engine-neutral scene description (`aurl-scene`) against MuJoCo's compiled model of the
//! same files, for every task: the same bodies in the same order with the same parents, frames,
//! masses, centres of mass and inertia tensors; the same joints, geoms (shape, size, pose and
//! contact parameters) and sites. An engine built from the description simulates what MuJoCo
//! simulates.

use aurl_gym::{Assets, JOINT_NAMES, TaskId};
use aurl_scene::{JointKind, Shape};
use aurl_sim::scene::{Physics, build};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtGeomBase;
use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

fn pose(position: [f64; 3], quat: [f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(quat[0], quat[1], quat[2], quat[3])),
    )
}

fn assert_pose(what: &str, ours: &Isometry3<f64>, mujoco: &Isometry3<f64>) {
    let moved = (ours.translation.vector - mujoco.translation.vector).norm();
    let turned = ours.rotation.angle_to(&mujoco.rotation);
    assert!(
        moved < 1e-9 && turned < 1e-7,
        "{what}: {moved:.2e} m and {turned:.2e} rad from MuJoCo's"
    );
}

fn close(what: &str, ours: f64, mujoco: f64) {
    assert!(
        (ours - mujoco).abs() <= 1e-9 * (1.0 + mujoco.abs()),
        "{what}: {ours} here, {mujoco} in MuJoCo"
    );
}

#[test]
fn every_task_s_scene_reads_as_mujoco_compiles_it() {
    let physics = Physics::default();
    for id in TaskId::ALL {
        let spec = id.spec();
        let scene = aurl_scene::assemble(&spec, &Assets::Embedded).unwrap();
        let model = build(&spec, &Assets::Embedded, &physics).unwrap();
        let name = |kind, i: usize| model.id_to_name(kind, i).unwrap_or_default().to_string();
        let nbody = model.nbody() as usize;
        let names: Vec<String> = (0..nbody)
            .map(|b| name(MjtObjBase::mjOBJ_BODY, b))
            .collect();
        let ours: Vec<&str> = scene.bodies.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(ours, names, "{id}: the bodies");
        let weld = scene.weld_roots();
        for (b, body) in scene.bodies.iter().enumerate() {
            let what = format!("{id}: body {}", body.name);
            assert_eq!(
                body.parent.unwrap_or(0),
                model.body_parentid()[b] as usize,
                "{what}'s parent"
            );
            assert_eq!(weld[b], model.body_weldid()[b] as usize, "{what}'s weld");
            assert_pose(
                &format!("{what}'s frame"),
                &body.pose,
                &pose(model.body_pos()[b], model.body_quat()[b]),
            );
            if b == 0 {
                continue;
            }
            let inertial = &body.inertial;
            close(
                &format!("{what}'s mass"),
                inertial.mass,
                model.body_mass()[b],
            );
            if inertial.mass > 0.0 {
                let frame = pose(model.body_ipos()[b], model.body_iquat()[b]);
                let r = frame.rotation.to_rotation_matrix();
                let tensor = r.matrix()
                    * Matrix3::from_diagonal(&Vector3::from(model.body_inertia()[b]))
                    * r.matrix().transpose();
                let scale = tensor.trace();
                assert!(
                    (inertial.com - frame.translation.vector).norm() < 1e-9,
                    "{what}'s centre of mass {:?}, MuJoCo's {:?}",
                    inertial.com,
                    frame.translation.vector
                );
                assert!(
                    (inertial.tensor - tensor).norm() <= 1e-9 * scale,
                    "{what}'s inertia\n{}MuJoCo's\n{tensor}",
                    inertial.tensor
                );
            }
            // Joints.
            let (adr, n) = (
                model.body_jntadr()[b].max(0) as usize,
                model.body_jntnum()[b] as usize,
            );
            assert_eq!(body.joints.len(), n, "{what}'s joints");
            for (k, joint) in body.joints.iter().enumerate() {
                let j = adr + k;
                let what = format!("{id}: joint {}", joint.name);
                assert_eq!(
                    joint.name,
                    name(MjtObjBase::mjOBJ_JOINT, j),
                    "{what}'s name"
                );
                let kind = match model.jnt_type()[j] {
                    MjtJoint::mjJNT_HINGE => JointKind::Hinge,
                    MjtJoint::mjJNT_SLIDE => JointKind::Slide,
                    MjtJoint::mjJNT_BALL => JointKind::Ball,
                    other => panic!("{what}: MuJoCo made a {other:?}"),
                };
                assert_eq!(joint.kind, kind, "{what}'s kind");
                assert!(
                    (joint.anchor - Vector3::from(model.jnt_pos()[j])).norm() < 1e-12,
                    "{what}'s anchor"
                );
                if kind != JointKind::Ball {
                    assert!(
                        (joint.axis.into_inner() - Vector3::from(model.jnt_axis()[j])).norm()
                            < 1e-12,
                        "{what}'s axis"
                    );
                }
                assert_eq!(
                    joint.range.is_some(),
                    model.jnt_limited()[j],
                    "{what}'s limit"
                );
                if let Some(range) = joint.range {
                    assert_eq!(range, model.jnt_range()[j], "{what}'s range");
                }
                close(
                    &format!("{what}'s stiffness"),
                    joint.stiffness,
                    model.jnt_stiffness()[j],
                );
                let dof = model.jnt_dofadr()[j] as usize;
                close(
                    &format!("{what}'s damping"),
                    joint.damping,
                    model.dof_damping()[dof],
                );
                // The arm's armature is the backend's servo model (`Physics`), not the URDF's.
                let armature = match JOINT_NAMES.iter().position(|n| *n == joint.name) {
                    Some(a) => physics.armature[a],
                    None => joint.armature,
                };
                close(
                    &format!("{what}'s armature"),
                    armature,
                    model.dof_armature()[dof],
                );
            }
        }
        // Geoms, in MuJoCo's order.
        assert_eq!(scene.geoms.len(), model.ngeom() as usize, "{id}: the geoms");
        for (g, geom) in scene.geoms.iter().enumerate() {
            let what = format!(
                "{id}: geom {g} {:?} of {}",
                geom.name, scene.bodies[geom.body].name
            );
            assert_eq!(geom.name, name(MjtObjBase::mjOBJ_GEOM, g), "{what}'s name");
            assert_eq!(geom.body, model.geom_bodyid()[g] as usize, "{what}'s body");
            assert_pose(
                &format!("{what}'s frame"),
                &geom.pose,
                &pose(model.geom_pos()[g], model.geom_quat()[g]),
            );
            let size = model.geom_size()[g];
            let (kind, expected) = match geom.shape {
                Shape::Box { half } => (MjtGeomBase::mjGEOM_BOX, half.to_vec()),
                Shape::Sphere { radius } => (MjtGeomBase::mjGEOM_SPHERE, vec![radius]),
                Shape::Capsule {
                    radius,
                    half_length,
                } => (MjtGeomBase::mjGEOM_CAPSULE, vec![radius, half_length]),
                Shape::Cylinder {
                    radius,
                    half_length,
                } => (MjtGeomBase::mjGEOM_CYLINDER, vec![radius, half_length]),
                Shape::Plane => (MjtGeomBase::mjGEOM_PLANE, vec![]),
            };
            assert_eq!(model.geom_type()[g], kind, "{what}'s type");
            for (k, v) in expected.iter().enumerate() {
                close(&format!("{what}'s size {k}"), *v, size[k]);
            }
            let c = &geom.contact;
            assert_eq!(
                (c.contype, c.conaffinity),
                (
                    model.geom_contype()[g] as u32,
                    model.geom_conaffinity()[g] as u32
                ),
                "{what}'s collision bits"
            );
            assert_eq!(
                i32::from(c.condim),
                model.geom_condim()[g],
                "{what}'s condim"
            );
            assert_eq!(c.friction, model.geom_friction()[g], "{what}'s friction");
            assert_eq!(c.solref, model.geom_solref()[g], "{what}'s solref");
            assert_eq!(c.solimp, model.geom_solimp()[g], "{what}'s solimp");
        }
        assert_eq!(scene.sites.len(), model.nsite() as usize, "{id}: the sites");
        for (s, site) in scene.sites.iter().enumerate() {
            let what = format!("{id}: site {}", site.name);
            assert_eq!(site.name, name(MjtObjBase::mjOBJ_SITE, s), "{what}'s name");
            assert_eq!(site.body, model.site_bodyid()[s] as usize, "{what}'s body");
            assert_pose(
                &what,
                &site.pose,
                &pose(model.site_pos()[s], model.site_quat()[s]),
            );
        }
    }
}
