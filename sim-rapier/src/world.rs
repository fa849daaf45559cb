//! A task's scene built in rapier from its engine-neutral description: one rapier body per
//! group of welded bodies, the arm and its tool one reduced-coordinate multibody rooted at the
//! mount, the work cell one fixed body, and MuJoCo's contact rules as physics hooks.

use crate::RapierError;
use aurl_gym::JOINT_NAMES;
use aurl_scene::{ARM_BODIES, ContactParams, Inertial, JointKind, Physics, Scene, Shape};
use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

/// rapier's vector from nalgebra's.
pub(crate) fn vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// nalgebra's vector from rapier's.
pub(crate) fn nvector(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A pose as position and row-major rotation, the sound model's and the grouper's convention.
pub(crate) fn position_and_rows(pose: &Isometry3<f64>) -> ([f64; 3], [f64; 9]) {
    let r = pose.rotation.to_rotation_matrix();
    let m = r.matrix();
    let rows = std::array::from_fn(|k| m[(k / 3, k % 3)]);
    (pose.translation.vector.into(), rows)
}

fn pose(p: &Isometry3<f64>) -> Pose {
    Pose::from(*p)
}

fn matrix(m: &Matrix3<f64>) -> rapier3d_f64::math::Matrix {
    rapier3d_f64::math::Matrix::from_cols(
        Vector::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]),
        Vector::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]),
        Vector::new(m[(0, 2)], m[(1, 2)], m[(2, 2)]),
    )
}

/// Where a joint's coordinates live in the multibody.
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointDofs {
    /// The multibody link it moves.
    pub link: usize,
    /// Its first degree of freedom in the multibody's generalised coordinates.
    pub dof: usize,
    /// How many it has (1, or 3 for a ball or three slides).
    pub count: usize,
    /// The spatial axis (0-2 linear, 3-5 angular) of its first coordinate in the link's joint.
    pub axis: usize,
}

/// Weight that the arm's bodies carry but the controller does not compensate: a tool part welded
/// to a compensated body, whose gravity the world applies by hand each step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Payload {
    pub body: RigidBodyHandle,
    pub mass: f64,
    /// Its centre of mass in the rapier body's frame.
    pub com: Vector3<f64>,
}

/// MuJoCo's contact rules, as rapier's physics hooks: which geoms touch, and how a pair's
/// friction and rebound mix.
pub(crate) struct MujocoRules {
    /// Each geom's contact parameters and weld group, by geom index (the collider's user data).
    geoms: Vec<(ContactParams, usize)>,
}

/// The coefficient of restitution of a linear spring and damper of damping ratio `zeta`:
/// the speed ratio across one half oscillation, none when it does not oscillate.
pub(crate) fn restitution(zeta: f64) -> f64 {
    if zeta >= 1.0 {
        0.0
    } else {
        (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp()
    }
}

impl MujocoRules {
    fn pair(
        &self,
        colliders: &ColliderSet,
        c1: ColliderHandle,
        c2: ColliderHandle,
    ) -> (&(ContactParams, usize), &(ContactParams, usize)) {
        let geom = |c: ColliderHandle| &self.geoms[colliders[c].user_data as usize];
        (geom(c1), geom(c2))
    }
}

impl PhysicsHooks for MujocoRules {
    fn filter_contact_pair(&self, context: &PairFilterContext) -> Option<SolverFlags> {
        let ((p1, weld1), (p2, weld2)) =
            self.pair(context.colliders, context.collider1, context.collider2);
        (weld1 != weld2 && p1.can_touch(p2)).then_some(SolverFlags::COMPUTE_RIGID_IMPULSES)
    }

    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let ((p1, _), (p2, _)) = self.pair(context.colliders, context.collider1, context.collider2);
        let (p1, p2) = (*p1, *p2);
        if let Some(manifold) = context.rigid_mut() {
            *manifold.friction = if p1.condim.max(p2.condim) == 1 {
                0.0
            } else {
                p1.friction[0].max(p2.friction[0])
            };
            *manifold.restitution = restitution((p1.solref[1] + p2.solref[1]) / 2.0);
        }
    }
}

/// A scene in rapier.
pub(crate) struct World {
    pub physics: PhysicsWorld,
    pub rules: MujocoRules,
    /// The multibody of everything that moves: the arm and its tool, and any loose part of the
    /// cell.
    pub multibody: MultibodyIndex,
    /// Per scene body, the rapier body it moves with (`None`: welded to the world) and its frame
    /// in that body's frame (in the world's, if welded to it).
    pub body_of: Vec<Option<RigidBodyHandle>>,
    pub offset: Vec<Isometry3<f64>>,
    /// Each scene body's weld group (`aurl_scene::Scene::weld_roots`).
    pub weld: Vec<usize>,
    /// The scene body of each geom.
    pub geom_body: Vec<usize>,
    /// Each scene joint's coordinates, by the scene's joint order (body by body).
    pub joints: Vec<(String, String, JointKind, JointDofs)>,
    /// The arm's six joints, in the robot's order (`None` in a scene without the arm).
    pub arm: Option<[JointDofs; 6]>,
    pub payloads: Vec<Payload>,
    pub physics_settings: Physics,
}

impl World {
    pub fn build(scene: &Scene, physics: &Physics) -> Result<World, RapierError> {
        let unsupported = |what: String| RapierError::Unsupported(what);
        let weld = scene.weld_roots();
        let world_poses = scene.world_poses();
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        let p = &mut world.integration_parameters;
        p.dt = physics.timestep;
        // Contacts as the step found them, with their own impulses: no clustering of manifolds
        // and no reuse of a previous step's points.
        p.contact_clustering = false;
        p.contact_recycling = false;
        // The scene's parts are centimetres across (5 mm beads in 8 mm walls): contacts are
        // predicted 5 mm ahead (a bead at 1 m/s moves 2 mm in a step).
        p.normalized_prediction_distance = 5e-3;
        // Penetration is pushed out at the natural frequency of the scene's stiffest contact,
        // 1 / (2 pi timeconst zeta) (MuJoCo's solref), each pair's rebound being its restitution.
        let stiffest = scene
            .geoms
            .iter()
            .filter(|g| !g.contact.is_visual())
            .map(|g| g.contact.solref[0] * g.contact.solref[1])
            .fold(f64::INFINITY, f64::min);
        if stiffest.is_finite() && stiffest > 0.0 {
            p.contact_softness.natural_frequency = 1.0 / (2.0 * std::f64::consts::PI * stiffest);
        }
        // Contacts with the fixed cell (every strike) have their own softness in rapier.
        p.static_contact_softness = p.contact_softness;

        let cell = world.insert_body(RigidBodyBuilder::fixed());
        let root = world.insert_body(RigidBodyBuilder::fixed());
        let n = scene.bodies.len();
        let mut body_of: Vec<Option<RigidBodyHandle>> = vec![None; n];
        let mut offset: Vec<Isometry3<f64>> = vec![Isometry3::identity(); n];
        let arm_body = |b: usize| ARM_BODIES.contains(&scene.bodies[b].name.as_str());
        let mut payloads = Vec::new();
        for b in 0..n {
            let root_of = weld[b];
            if root_of == 0 {
                offset[b] = world_poses[b];
                continue;
            }
            offset[b] = world_poses[root_of].inverse() * world_poses[b];
            if root_of != b {
                body_of[b] = body_of[root_of];
                continue;
            }
            // A moving group: its bodies' masses in its frame, the compensated and the rest.
            let members: Vec<usize> = (b..n).filter(|&c| weld[c] == b).collect();
            let in_group = |c: usize| {
                scene.bodies[c]
                    .inertial
                    .moved(&(world_poses[b].inverse() * world_poses[c]))
            };
            let total = members
                .iter()
                .fold(Inertial::ZERO, |sum, &c| sum.plus(&in_group(c)));
            let compensated = members.iter().any(|&c| arm_body(c));
            let payload = members
                .iter()
                .filter(|&&c| !arm_body(c))
                .fold(Inertial::ZERO, |sum, &c| sum.plus(&in_group(c)));
            if total.mass <= 0.0 {
                return Err(unsupported(format!(
                    "the moving body {} has no mass",
                    scene.bodies[b].name
                )));
            }
            let handle = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .user_data(b as u128)
                    .pose(pose(&world_poses[b]))
                    .can_sleep(false)
                    .gravity_scale(if compensated { 0.0 } else { 1.0 })
                    .additional_mass_properties(MassProperties::with_inertia_matrix(
                        vector(&total.com),
                        total.mass,
                        matrix(&total.tensor),
                    )),
            );
            if compensated && payload.mass > 0.0 {
                payloads.push(Payload {
                    body: handle,
                    mass: payload.mass,
                    com: payload.com,
                });
            }
            body_of[b] = Some(handle);
        }

        let mut geom_body = Vec::with_capacity(scene.geoms.len());
        let mut rules = MujocoRules { geoms: Vec::new() };
        for (g, geom) in scene.geoms.iter().enumerate() {
            geom_body.push(geom.body);
            rules.geoms.push((geom.contact, weld[geom.body]));
            if geom.contact.is_visual() {
                continue;
            }
            if geom.contact.solref.iter().any(|v| *v <= 0.0) {
                // MuJoCo's direct (negative) stiffness and damping have no restitution here.
                return Err(unsupported(format!(
                    "geom {g} {:?}: solref {:?}, which is not a time constant and a damping ratio",
                    geom.name, geom.contact.solref
                )));
            }
            let mut at = offset[geom.body] * geom.pose;
            let builder = match geom.shape {
                Shape::Box { half } => ColliderBuilder::cuboid(half[0], half[1], half[2]),
                Shape::Sphere { radius } => ColliderBuilder::ball(radius),
                Shape::Capsule {
                    radius,
                    half_length,
                } => ColliderBuilder::capsule_z(half_length, radius),
                Shape::Cylinder {
                    radius,
                    half_length,
                } => {
                    // rapier's cylinders stand along y, the description's along z.
                    at *= UnitQuaternion::from_axis_angle(
                        &Vector3::x_axis(),
                        std::f64::consts::FRAC_PI_2,
                    );
                    ColliderBuilder::cylinder(half_length, radius)
                }
                Shape::Plane => {
                    ColliderBuilder::halfspace(nalgebra::Unit::new_unchecked(Vector::Z))
                }
            };
            let collider = builder
                .position(pose(&at))
                .density(0.0)
                .user_data(g as u128)
                .active_hooks(
                    ActiveHooks::FILTER_CONTACT_PAIRS | ActiveHooks::MODIFY_SOLVER_CONTACTS,
                );
            world.insert_collider(collider, Some(body_of[geom.body].unwrap_or(cell)));
        }

        // The joints, parents first: each moving group on its parent's body (the mount's root
        // if the parent is welded to the world).
        for b in 1..n {
            let Some(handle) = body_of[b].filter(|_| weld[b] == b) else {
                continue;
            };
            let body = &scene.bodies[b];
            let parent = body.parent.expect("only the world has no parent");
            let (parent_handle, parent_frame) = match body_of[parent] {
                Some(h) => (h, offset[parent]),
                None => (root, world_poses[parent]),
            };
            let in_parent = parent_frame * body.pose;
            let what = |why: &str| unsupported(format!("body {}: {why}", body.name));
            let (locked, frame2) = match body.joints.as_slice() {
                [j] => {
                    let turn = UnitQuaternion::rotation_between(&Vector3::x(), &j.axis)
                        .unwrap_or_else(|| {
                            UnitQuaternion::from_axis_angle(
                                &Vector3::z_axis(),
                                std::f64::consts::PI,
                            )
                        });
                    let frame = Isometry3::from_parts(j.anchor.into(), turn);
                    match j.kind {
                        JointKind::Hinge => (JointAxesMask::LOCKED_REVOLUTE_AXES, frame),
                        JointKind::Slide => (JointAxesMask::LOCKED_PRISMATIC_AXES, frame),
                        JointKind::Ball => (
                            JointAxesMask::LOCKED_SPHERICAL_AXES,
                            Isometry3::from_parts(j.anchor.into(), UnitQuaternion::identity()),
                        ),
                    }
                }
                [a, b2, c] if [a, b2, c].iter().all(|j| j.kind == JointKind::Slide) => {
                    let axes = Matrix3::from_columns(&[
                        a.axis.into_inner(),
                        b2.axis.into_inner(),
                        c.axis.into_inner(),
                    ]);
                    if (axes.transpose() * axes - Matrix3::identity()).norm() > 1e-9
                        || axes.determinant() < 0.0
                    {
                        return Err(what(
                            "three slides whose axes are not a right-handed orthonormal set",
                        ));
                    }
                    let turn = UnitQuaternion::from_matrix(&axes);
                    (
                        JointAxesMask::ANG_AXES,
                        Isometry3::from_parts(Vector3::zeros().into(), turn),
                    )
                }
                _ => {
                    return Err(what(
                        "a combination of joints other than one hinge, slide or ball, or three slides",
                    ));
                }
            };
            let mut joint = GenericJointBuilder::new(locked)
                .local_frame1(pose(&(in_parent * frame2)))
                .local_frame2(pose(&frame2));
            // Each coordinate's limit: a hinge's angle, or the k-th slide's travel.
            for (k, j) in body.joints.iter().enumerate() {
                let Some(range) = j.range else {
                    continue;
                };
                let axis = match j.kind {
                    JointKind::Hinge => JointAxis::AngX,
                    JointKind::Slide => [JointAxis::LinX, JointAxis::LinY, JointAxis::LinZ][k],
                    JointKind::Ball => return Err(what("a limited ball joint")),
                };
                joint = joint.limits(axis, range);
            }
            if let [j] = body.joints.as_slice()
                && let Some(a) = JOINT_NAMES.iter().position(|n| *n == j.name)
            {
                joint = joint
                    .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                    .set_motor(
                        JointAxis::AngX,
                        0.0,
                        0.0,
                        physics.servo_kp[a],
                        physics.servo_kv[a],
                    )
                    .motor_max_force(JointAxis::AngX, aurl_gym::UR10_CB3.torque[a]);
            }
            world
                .insert_multibody_joint(parent_handle, handle, joint.build())
                .ok_or_else(|| what("rapier refused its joint"))?;
        }
        let link = world
            .multibody_joints
            .rigid_body_link(root)
            .copied()
            .ok_or_else(|| unsupported("nothing moves in the scene".into()))?;
        let multibody = link.multibody;
        {
            let PhysicsWorld {
                bodies,
                multibody_joints,
                ..
            } = &mut world;
            let mb = multibody_joints
                .get_multibody_mut(multibody)
                .expect("just built");
            mb.forward_kinematics(bodies, true);
        }

        // Each joint's coordinates, and its damping, armature and spring.
        let mut joints = Vec::new();
        let mut arm = [None; 6];
        {
            let PhysicsWorld {
                multibody_joints, ..
            } = &mut world;
            for b in 1..n {
                let Some(handle) = body_of[b].filter(|_| weld[b] == b) else {
                    continue;
                };
                let id = multibody_joints
                    .rigid_body_link(handle)
                    .expect("every moving group is a link")
                    .id;
                let mb = multibody_joints
                    .get_multibody_mut(multibody)
                    .expect("one multibody");
                let dof = mb.link(id).expect("its link").assembly_id();
                let body = &scene.bodies[b];
                for (k, j) in body.joints.iter().enumerate() {
                    let (count, axis, first) = match j.kind {
                        JointKind::Hinge => (1, 3, dof),
                        JointKind::Ball => (3, 3, dof),
                        JointKind::Slide => (1, k, dof + k),
                    };
                    let armature = JOINT_NAMES
                        .iter()
                        .position(|n| *n == j.name)
                        .map_or(j.armature, |a| physics.armature[a]);
                    for d in first..first + count {
                        mb.damping_mut()[d] = j.damping;
                        mb.armature_mut()[d] = armature;
                    }
                    if j.stiffness != 0.0 && j.kind == JointKind::Ball {
                        return Err(unsupported(format!(
                            "joint {}: a ball joint's spring (rapier's ball coordinates are no rotation to pull back)",
                            j.name
                        )));
                    }
                    if j.stiffness != 0.0 {
                        mb.link_mut(id)
                            .expect("its link")
                            .joint
                            .set_spring(axis, j.stiffness, 0.0);
                    }
                    let dofs = JointDofs {
                        link: id,
                        dof: first,
                        count,
                        axis,
                    };
                    if let Some(a) = JOINT_NAMES.iter().position(|n| *n == j.name) {
                        arm[a] = Some(dofs);
                    }
                    joints.push((j.name.clone(), body.name.clone(), j.kind, dofs));
                }
            }
        }
        let arm = match arm {
            [Some(a0), Some(a1), Some(a2), Some(a3), Some(a4), Some(a5)] => {
                Some([a0, a1, a2, a3, a4, a5])
            }
            [None, None, None, None, None, None] => None,
            _ => {
                return Err(unsupported(
                    "the scene has some of the arm's joints, not all six".into(),
                ));
            }
        };
        Ok(World {
            physics: world,
            rules,
            multibody,
            body_of,
            offset,
            weld,
            geom_body,
            joints,
            arm,
            payloads,
            physics_settings: physics.clone(),
        })
    }

    pub fn multibody(&self) -> &Multibody {
        self.physics
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("built with one")
    }

    /// The scene body `b`'s frame in the world now.
    pub fn body_pose(&self, b: usize) -> Isometry3<f64> {
        match self.body_of[b] {
            Some(h) => Isometry3::from(*self.physics.bodies[h].position()) * self.offset[b],
            None => self.offset[b],
        }
    }

    /// Joint coordinate `axis` of a link's joint (a hinge's angle, a slide's travel).
    pub fn coordinate(&self, dofs: &JointDofs) -> f64 {
        self.multibody()
            .link(dofs.link)
            .expect("its link")
            .joint()
            .coords()[dofs.axis]
    }

    /// Sets the servos' reference of the arm's joints.
    pub fn set_servo_reference(&mut self, q: &[f64; 6], qd: &[f64; 6]) {
        let (kp, kv) = (
            self.physics_settings.servo_kp,
            self.physics_settings.servo_kv,
        );
        let Some(arm) = self.arm else {
            return;
        };
        let mb = self
            .physics
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("built with one");
        for (j, dofs) in arm.iter().enumerate() {
            mb.link_mut(dofs.link)
                .expect("its link")
                .joint
                .data
                .set_motor(JointAxis::AngX, q[j], qd[j], kp[j], kv[j]);
        }
    }

    /// Moves joints to coordinates from the reference configuration: `moves` holds (first
    /// degree of freedom, displacement); the rapier bodies follow.
    pub fn displace(&mut self, moves: &[(usize, f64)]) {
        let PhysicsWorld {
            bodies,
            multibody_joints,
            ..
        } = &mut self.physics;
        let mb = multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("built with one");
        let mut disp = vec![0.0; mb.ndofs()];
        for &(d, v) in moves {
            disp[d] += v;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(bodies, false);
        mb.update_rigid_bodies(bodies, true);
    }

    /// One physics step, the tool parts' weight applied first.
    pub fn step(&mut self) {
        self.apply_payload_weight();
        let World { physics, rules, .. } = self;
        physics.step_with_events(rules, &());
    }

    /// Applies the weight of the tool parts welded to the arm's compensated bodies.
    fn apply_payload_weight(&mut self) {
        let g = self.physics.gravity;
        for p in &self.payloads {
            let rb = &mut self.physics.bodies[p.body];
            let at = Isometry3::from(*rb.position()).transform_point(&p.com.into());
            // Both: a force at a point adds a torque too, which `reset_forces` leaves.
            rb.reset_forces(false);
            rb.reset_torques(false);
            rb.add_force_at_point(g * p.mass, vector(&at.coords), false);
        }
    }
}
