//! The rapier side of the contact-event stream: every contact point rapier solved in a step
//! becomes an engine-neutral `ContactSample` (its force from the normal impulse the step
//! applied, its approach and slip from the bodies' velocities before the step, its place where
//! the step found it), grouped by `aurl_gym::contact_grouping` as the MuJoCo backend's are.
//! At an impact's onset the grouper asks for the mass the impact meets, here from the
//! multibody's Jacobians and its factorised mass matrix.

use crate::world::{World, nvector, position_and_rows};
use aurl_gym::contact_grouping::{
    ContactGrouper, ImpactProbe, body_label, geom_label, to_body_frame,
};
use aurl_gym::{ContactEvents, ContactSample};
use aurl_scene::Scene;
use nalgebra::{DVector, Isometry3, Point3, Vector3, Vector6};
use rapier3d_f64::prelude::*;
use std::collections::HashMap;

/// A rapier body's state at the start of a step.
#[derive(Clone, Copy, Debug)]
struct Before {
    pose: Isometry3<f64>,
    linvel: Vector3<f64>,
    angvel: Vector3<f64>,
    com: Vector3<f64>,
}

/// Records the contacts of each step of one episode.
pub(crate) struct ContactRecorder {
    grouper: ContactGrouper,
    before: HashMap<RigidBodyHandle, Before>,
    samples: Vec<ContactSample>,
    timestep: f64,
}

impl ContactRecorder {
    pub fn new(scene: &Scene, timestep: f64) -> ContactRecorder {
        let bodies: Vec<String> = scene
            .bodies
            .iter()
            .enumerate()
            .map(|(b, body)| body_label(&body.name, b))
            .collect();
        let geoms = scene
            .geoms
            .iter()
            .enumerate()
            .map(|(g, geom)| geom_label(&geom.name, &bodies[geom.body], g))
            .collect();
        ContactRecorder {
            grouper: ContactGrouper::new(bodies, geoms, timestep),
            before: HashMap::new(),
            samples: Vec::new(),
            timestep,
        }
    }

    /// Starts a new episode (keeps the name tables).
    pub fn clear(&mut self) {
        self.grouper.clear();
    }

    /// Keeps the moving bodies' state before a step, which the step's contacts were found in.
    /// A multibody link's velocity is its Jacobian times the generalised velocity: rapier
    /// writes a link body's own velocity back a substep early, before the position correction.
    pub fn before_step(&mut self, world: &World) {
        self.before.clear();
        let links = &world.physics.multibody_joints;
        let mb = world.multibody();
        let v = mb.generalized_velocity();
        for (handle, rb) in world.physics.bodies.iter() {
            if !rb.is_dynamic() {
                continue;
            }
            let (linvel, angvel) = match links.rigid_body_link(handle) {
                Some(link) => {
                    let twist = mb.body_jacobian(link.id) * v;
                    (
                        Vector3::new(twist[0], twist[1], twist[2]),
                        Vector3::new(twist[3], twist[4], twist[5]),
                    )
                }
                None => (nvector(rb.linvel()), nvector(rb.angvel())),
            };
            self.before.insert(
                handle,
                Before {
                    pose: Isometry3::from(*rb.position()),
                    linvel,
                    angvel,
                    com: nvector(rb.center_of_mass()),
                },
            );
        }
    }

    /// Records the contacts of the step that just ran, which started at `t`; returns the normal
    /// force the work cell took from moving bodies in it, N.
    pub fn record(&mut self, world: &World, t: f64) -> f64 {
        self.samples.clear();
        let mut cell_force = 0.0;
        let colliders = &world.physics.colliders;
        let at_start = |c: ColliderHandle| -> (Isometry3<f64>, Option<Before>) {
            let collider = &colliders[c];
            let local = collider
                .position_wrt_parent()
                .map_or_else(Isometry3::identity, |p| Isometry3::from(*p));
            match collider.parent().and_then(|h| self.before.get(&h)) {
                Some(before) => (before.pose * local, Some(*before)),
                None => (Isometry3::from(*collider.position()), None),
            }
        };
        let velocity = |side: &Option<Before>, p: &Vector3<f64>| match side {
            Some(b) => b.linvel + b.angvel.cross(&(p - b.com)),
            None => Vector3::zeros(),
        };
        for pair in world.physics.narrow_phase.contact_pairs() {
            let (g1, g2) = (
                colliders[pair.collider1].user_data as usize,
                colliders[pair.collider2].user_data as usize,
            );
            let (b1, b2) = (world.geom_body[g1], world.geom_body[g2]);
            let ((pose1, side1), (pose2, side2)) =
                (at_start(pair.collider1), at_start(pair.collider2));
            let touches_cell = (world.weld[b1] == 0) != (world.weld[b2] == 0);
            for manifold in pair.manifolds() {
                if !manifold
                    .data
                    .solver_flags
                    .contains(SolverFlags::COMPUTE_RIGID_IMPULSES)
                {
                    continue;
                }
                let normal = pose1.rotation * nvector(manifold.local_n1);
                // The points the solver saw, whose impulses are this step's (the others keep
                // what the last step wrote).
                for solver in &manifold.data.solver_contacts {
                    let Some(point) = manifold.points.get(solver.contact_indices()[0] as usize)
                    else {
                        continue;
                    };
                    let impulse = point.data.impulse.max(0.0);
                    if point.dist > 0.0 && impulse == 0.0 {
                        continue;
                    }
                    let p1 = pose1.transform_point(&Point3::from(nvector(point.local_p1)));
                    let p2 = pose2.transform_point(&Point3::from(nvector(point.local_p2)));
                    let p = (p1.coords + p2.coords) / 2.0;
                    let relative: Vector3<f64> = velocity(&side2, &p) - velocity(&side1, &p);
                    let along = relative.dot(&normal);
                    let force = impulse / self.timestep;
                    if touches_cell {
                        cell_force += force;
                    }
                    self.samples.push(ContactSample {
                        t,
                        body1: b1 as u16,
                        body2: b2 as u16,
                        geom1: g1 as u16,
                        geom2: g2 as u16,
                        position: p.into(),
                        normal: normal.into(),
                        normal_force: force,
                        depth: (-point.dist).max(0.0),
                        normal_speed: -along,
                        tangential_speed: (relative - normal * along).norm(),
                    });
                }
            }
        }
        let mut probe = Probe {
            world,
            before: &self.before,
        };
        self.grouper.step(t, self.samples.drain(..), &mut probe);
        cell_force
    }

    /// Closes every open contact and returns the episode's events, impacts in onset order.
    pub fn finish(&mut self) -> ContactEvents {
        self.grouper.finish()
    }
}

/// What the grouper asks rapier at an impact's onset.
struct Probe<'a> {
    world: &'a World,
    before: &'a HashMap<RigidBodyHandle, Before>,
}

impl Probe<'_> {
    /// How a unit push along `normal` at `point` on scene body `body` moves the multibody's
    /// coordinates: J^T (n, r x n), zero for a body welded to the world.
    fn generalised(
        &self,
        body: u16,
        point: &Vector3<f64>,
        normal: &Vector3<f64>,
    ) -> Option<DVector<f64>> {
        let handle = self.world.body_of[body as usize]?;
        let link = self
            .world
            .physics
            .multibody_joints
            .rigid_body_link(handle)?;
        let mb = self.world.multibody();
        let com = nvector(self.world.physics.bodies[handle].center_of_mass());
        let arm = (point - com).cross(normal);
        let wrench = Vector6::new(normal.x, normal.y, normal.z, arm.x, arm.y, arm.z);
        Some(mb.body_jacobian(link.id).tr_mul(&wrench))
    }
}

impl ImpactProbe for Probe<'_> {
    /// 1 / (n^T J M^-1 J^T n) over every degree of freedom of the multibody, J the difference
    /// of the two bodies' point Jacobians; infinite where neither body can move.
    fn effective_mass(&mut self, bodies: (u16, u16), point: [f64; 3], normal: [f64; 3]) -> f64 {
        let (p, n) = (Vector3::from(point), Vector3::from(normal));
        let (j1, j2) = (
            self.generalised(bodies.0, &p, &n),
            self.generalised(bodies.1, &p, &n),
        );
        let j = match (j1, j2) {
            (None, None) => return f64::INFINITY,
            (Some(j1), None) => -j1,
            (None, Some(j2)) => j2,
            (Some(j1), Some(j2)) => j2 - j1,
        };
        // Factorised by the step that found the contact (the probe runs after a step only).
        let inverse = match self.world.multibody().inv_augmented_mass().solve(&j) {
            Some(w) => j.dot(&w),
            None => {
                tracing::warn!(
                    "the multibody's mass matrix is not factorised; the impact is taken as rigid"
                );
                return f64::INFINITY;
            }
        };
        if inverse > 0.0 {
            1.0 / inverse
        } else {
            f64::INFINITY
        }
    }

    fn local(&self, body: u16, point: [f64; 3]) -> [f64; 3] {
        let b = body as usize;
        let pose = match self.world.body_of[b].and_then(|h| self.before.get(&h)) {
            Some(before) => before.pose * self.world.offset[b],
            None => self.world.body_pose(b),
        };
        to_body_frame(&position_and_rows(&pose), point)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_scene::Physics;

    /// A 50 g ball on a vertical slide dropped from rest onto a plane: one impact at the
    /// free-fall time and speed, whose impulse is m v for a critically damped contact (MuJoCo's
    /// `solref` damping ratio 1: no rebound), meeting the ball's own mass; then it rests.
    #[test]
    fn a_dropped_ball_makes_one_impact_then_rests() {
        let xml = r#"<mujoco><worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
            <body name="ball" pos="0 0 0.2"><joint name="drop" type="slide" axis="0 0 1"/>
            <geom name="ball" type="sphere" size="0.02" mass="0.05" solref="0.005 1"/></body>
            </worldbody></mujoco>"#;
        let scene = aurl_scene::mjcf::parse(xml, "drop.xml").unwrap();
        let physics = Physics {
            timestep: 0.001,
            ..Physics::default()
        };
        let mut world = World::build(&scene, &physics).unwrap();
        let mut recorder = ContactRecorder::new(&scene, physics.timestep);
        for step in 0..1000 {
            recorder.before_step(&world);
            world.step();
            recorder.record(&world, step as f64 * physics.timestep);
        }
        let events = recorder.finish();
        assert_eq!(events.impacts.len(), 1, "{:?}", events.impacts);
        let impact = events.impacts[0];
        let (g, drop, m) = (9.81_f64, 0.2 - 0.02, 0.05);
        let (v, t_hit) = ((2.0 * g * drop).sqrt(), (2.0 * drop / g).sqrt());
        assert!(
            (impact.onset - t_hit).abs() < 0.003,
            "onset {} vs {t_hit}",
            impact.onset
        );
        assert!(
            (impact.approach_speed - v).abs() < 0.05 * v,
            "{} vs {v}",
            impact.approach_speed
        );
        assert!(
            impact.impulse >= 0.9 * m * v && impact.impulse <= 1.2 * m * v,
            "impulse {} against m v = {}",
            impact.impulse,
            m * v
        );
        assert!(
            (impact.effective_mass - m).abs() < 1e-6,
            "effective mass {}",
            impact.effective_mass
        );
        assert_eq!(events.bodies[impact.body1 as usize], "world");
        assert_eq!(events.bodies[impact.body2 as usize], "ball");
        assert!(impact.normal[2] > 0.99, "{:?}", impact.normal);
        let [x, y, z] = impact.local2;
        assert!(
            x.abs() < 1e-3 && y.abs() < 1e-3 && (z + 0.02).abs() < 3e-3,
            "{:?}",
            impact.local2
        );
        // At rest it presses with its weight.
        let rest = events
            .sustained
            .last()
            .expect("the ball rests on the floor");
        let force = rest.mean_normal_force();
        assert!(
            (force - m * g).abs() < 0.1 * m * g,
            "resting force {force} N"
        );
    }
}
