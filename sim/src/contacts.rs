//! The MuJoCo side of the contact-event stream: every contact MuJoCo found in a step becomes an
//! engine-neutral `ContactSample` (its force from `mj_contactForce`, its approach and slip from
//! the two geoms' point velocities), and `aurl_gym::contact_grouping` groups them into impacts
//! and sustained contacts, asking this module for what only MuJoCo knows at an impact's onset:
//! the mass the impact meets (over every degree of freedom) and the place in each body's frame.

use aurl_gym::contact_grouping::{
    ContactGrouper, ImpactProbe, body_label, geom_label, to_body_frame,
};
use aurl_gym::{ContactEvents, ContactSample};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Vector3};

/// Records the contacts of each step of one episode.
#[derive(Debug)]
pub struct ContactRecorder {
    grouper: ContactGrouper,
    geom_body: Vec<u16>,
    /// Bodies welded to the world (the work cell).
    static_body: Vec<bool>,
    /// Normal force between the work cell and moving bodies in the last step, N.
    last_cell_force: f64,
    /// The last step's samples (a buffer reused step after step).
    samples: Vec<ContactSample>,
}

/// What the grouper asks MuJoCo at an impact's onset, from the state of one step.
struct Probe<'a, M: ModelType> {
    data: &'a MjData<M>,
    /// The step's factorised mass matrix, made at the step's first impact.
    inertia: Option<Option<Cholesky<f64, Dyn>>>,
}

impl<M: ModelType> ImpactProbe for Probe<'_, M> {
    fn effective_mass(&mut self, bodies: (u16, u16), point: [f64; 3], normal: [f64; 3]) -> f64 {
        effective_mass(self.data, &mut self.inertia, bodies, point, normal)
    }

    fn local(&self, body: u16, point: [f64; 3]) -> [f64; 3] {
        let b = body as usize;
        to_body_frame(&(self.data.xpos()[b], self.data.xmat()[b]), point)
    }
}

/// Velocity of the material point of `geom` at `point`, world frame.
fn point_velocity<M: ModelType>(
    data: &MjData<M>,
    geom: usize,
    point: &Vector3<f64>,
) -> Vector3<f64> {
    let v = data.object_velocity(MjtObjBase::mjOBJ_GEOM, geom, false);
    let (angular, linear) = (
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    );
    linear + angular.cross(&(point - Vector3::from(data.geom_xpos()[geom])))
}

/// The mass an impact at `point` along `normal` between `body1` and `body2` meets, kg:
/// 1 / (n^T J M^-1 J^T n), J the difference of the bodies' point Jacobians, over every degree of
/// freedom of the scene, so that a blade on its hinges or a bead in its shell weighs what the
/// parts it drags along add. Infinite where neither body can move. `inertia` caches the
/// factorised mass matrix for the step.
fn effective_mass<M: ModelType>(
    data: &MjData<M>,
    inertia: &mut Option<Option<Cholesky<f64, Dyn>>>,
    bodies: (u16, u16),
    point: [f64; 3],
    normal: [f64; 3],
) -> f64 {
    let nv = data.qvel().len();
    let factor = inertia.get_or_insert_with(|| {
        let mut dense = vec![0.0; nv * nv];
        data.full_m(&mut dense).ok()?;
        Cholesky::new(DMatrix::from_row_slice(nv, nv, &dense))
    });
    let Some(factor) = factor else {
        // Never seen: MuJoCo's mass matrix is positive definite. Should it fail, the bodies'
        // own masses bound the impact instead, rather than a silent infinite one.
        tracing::warn!("the mass matrix did not factorise; the impact takes the bodies' masses");
        let m = |b: u16| {
            let b = b as usize;
            if data.model().body_weldid()[b] == 0 {
                f64::INFINITY
            } else {
                data.model().body_mass()[b]
            }
        };
        let (m1, m2) = (m(bodies.0), m(bodies.1));
        return if m1.is_infinite() {
            m2
        } else if m2.is_infinite() {
            m1
        } else {
            m1 * m2 / (m1 + m2)
        };
    };
    let (j1, _) = data.jac(true, false, &point, bodies.0 as usize);
    let (j2, _) = data.jac(true, false, &point, bodies.1 as usize);
    // Rows x, y, z of each 3 x nv Jacobian, row-major.
    let along = DVector::from_fn(nv, |k, _| {
        (0..3)
            .map(|r| normal[r] * (j2[r * nv + k] - j1[r * nv + k]))
            .sum::<f64>()
    });
    let inverse = along.dot(&factor.solve(&along));
    if inverse > 0.0 {
        1.0 / inverse
    } else {
        f64::INFINITY
    }
}

impl ContactRecorder {
    pub fn new(model: &MjModel) -> Self {
        let name = |kind, id: usize| model.id_to_name(kind, id).unwrap_or_default();
        let bodies: Vec<String> = (0..model.nbody() as usize)
            .map(|b| body_label(name(MjtObjBase::mjOBJ_BODY, b), b))
            .collect();
        let geom_body: Vec<u16> = model.geom_bodyid().iter().map(|&b| b as u16).collect();
        let geoms = (0..model.ngeom() as usize)
            .map(|g| {
                geom_label(
                    name(MjtObjBase::mjOBJ_GEOM, g),
                    &bodies[geom_body[g] as usize],
                    g,
                )
            })
            .collect();
        let static_body = model.body_weldid().iter().map(|&w| w == 0).collect();
        Self {
            grouper: ContactGrouper::new(bodies, geoms, model.opt().timestep),
            geom_body,
            static_body,
            last_cell_force: 0.0,
            samples: Vec::new(),
        }
    }

    /// Starts a new episode (keeps the name tables).
    pub fn clear(&mut self) {
        self.grouper.clear();
    }

    /// Records the contacts found by the step that just ran; `t` is the time of the state they
    /// were computed from (the step's start).
    pub fn record<M: ModelType>(&mut self, data: &MjData<M>, t: f64) {
        self.samples.clear();
        self.last_cell_force = 0.0;
        for (i, c) in data.contact().iter().enumerate() {
            if c.exclude != 0 || c.geom1 < 0 || c.geom2 < 0 {
                continue;
            }
            let (g1, g2) = (c.geom1 as usize, c.geom2 as usize);
            let force = data.contact_force(i)[0].max(0.0);
            let normal = [c.frame[0], c.frame[1], c.frame[2]];
            let (n, p) = (Vector3::from(normal), Vector3::from(c.pos));
            let relative = point_velocity(data, g2, &p) - point_velocity(data, g1, &p);
            let along = relative.dot(&n);
            let slip = (relative - n * along).norm();
            let depth = (-c.dist).max(0.0);
            let (body1, body2) = (self.geom_body[g1], self.geom_body[g2]);
            if self.static_body[body1 as usize] != self.static_body[body2 as usize] {
                self.last_cell_force += force;
            }
            self.samples.push(ContactSample {
                t,
                body1,
                body2,
                geom1: g1 as u16,
                geom2: g2 as u16,
                position: c.pos,
                normal,
                normal_force: force,
                depth,
                normal_speed: -along,
                tangential_speed: slip,
            });
        }
        let mut probe = Probe {
            data,
            inertia: None,
        };
        self.grouper.step(t, self.samples.drain(..), &mut probe);
    }

    /// Normal force the work cell took from moving bodies in the last recorded step, N.
    pub fn last_cell_force(&self) -> f64 {
        self.last_cell_force
    }

    /// Closes every open contact and returns the episode's events, impacts in onset order.
    pub fn finish(&mut self) -> ContactEvents {
        self.grouper.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The contact events of `steps` physics steps of the scene `xml`, from its initial state.
    fn record_steps(xml: &str, steps: usize) -> ContactEvents {
        let model = MjModel::from_xml_string(xml).unwrap();
        let mut data = MjData::new(&model);
        let mut rec = ContactRecorder::new(&model);
        for _ in 0..steps {
            let t = data.time();
            data.step();
            rec.record(&data, t);
        }
        rec.finish()
    }

    /// A 50 g ball dropped from rest onto a plane: one impact whose impulse is m (1 + e) v at most
    /// and at least m v, arriving at the free-fall time; then it rests (a sustained contact
    /// pressing with its weight).
    #[test]
    fn a_dropped_ball_makes_one_impact_then_rests() {
        let xml = r#"<mujoco><option timestep="0.001" integrator="implicitfast"/>
            <worldbody><geom name="floor" type="plane" size="1 1 0.1"/>
            <body name="ball" pos="0 0 0.2"><freejoint/>
            <geom name="ball" type="sphere" size="0.02" mass="0.05" solref="0.005 1"/></body></worldbody></mujoco>"#;
        let events = record_steps(xml, 1000);
        assert_eq!(events.impacts.len(), 1, "{:?}", events.impacts);
        let impact = events.impacts[0];
        let g: f64 = 9.81;
        let drop = 0.2 - 0.02;
        let v = (2.0 * g * drop).sqrt();
        let t_hit = (2.0 * drop / g).sqrt();
        assert!(
            (impact.onset - t_hit).abs() < 0.002,
            "onset {} vs {t_hit}",
            impact.onset
        );
        assert!(
            (impact.approach_speed - v).abs() < 0.05 * v,
            "{} vs {v}",
            impact.approach_speed
        );
        assert!(
            impact.impulse >= 0.9 * 0.05 * v && impact.impulse <= 2.1 * 0.05 * v,
            "impulse {}",
            impact.impulse
        );
        // Struck straight below its centre, a free ball meets its own mass.
        assert!(
            (impact.effective_mass - 0.05).abs() < 1e-6,
            "effective mass {}",
            impact.effective_mass
        );
        assert_eq!(events.bodies[impact.body1 as usize], "world");
        assert_eq!(events.bodies[impact.body2 as usize], "ball");
        assert!(impact.normal[2] > 0.99);
        // Struck at the bottom of the ball, in the ball's frame (which has not turned).
        let [x, y, z] = impact.local2;
        assert!(
            x.abs() < 1e-3 && y.abs() < 1e-3 && (z + 0.02).abs() < 2e-3,
            "{:?}",
            impact.local2
        );
        let rest = events
            .sustained
            .last()
            .expect("the ball rests on the floor");
        assert!(
            (rest.mean_normal_force() - 0.05 * g).abs() < 0.05,
            "{}",
            rest.mean_normal_force()
        );
        assert!(rest.mean_slip_speed() < 1e-3);
    }

    /// A thin rod of mass m on a hinge at one end, falling onto a block under its tip: the tip
    /// meets I / d^2 = m / 3 (L / d)^2, d the tip's lever arm, not the rod's mass.
    #[test]
    fn a_hinged_rod_struck_at_its_tip_weighs_a_third_of_its_mass() {
        let xml = r#"<mujoco><option timestep="0.0005"/>
            <worldbody><geom name="block" type="box" pos="0.3 0 0.01" size="0.02 0.02 0.01"/>
            <body name="rod" pos="0 0 0.05"><joint type="hinge" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.001" mass="0.03"/></body>
            </worldbody></mujoco>"#;
        let events = record_steps(xml, 1000);
        let impact = events.impacts.first().expect("the tip strikes the block");
        let lever = impact.position[0];
        let expected = 0.03 / 3.0 * (0.3 / lever).powi(2);
        assert!(
            (impact.effective_mass / expected - 1.0).abs() < 0.03,
            "effective mass {} vs {expected} (lever {lever})",
            impact.effective_mass
        );
    }

    /// A box pushed sideways over a plane slides: a sustained contact whose slip speed is the
    /// box's own speed at every step, pressing with its weight, and whose slip distance is how
    /// far the box moved.
    #[test]
    fn a_sliding_box_reports_its_slip_speed() {
        let xml = r#"<mujoco><option timestep="0.001"/>
            <worldbody><geom name="floor" type="plane" size="2 2 0.1" friction="0.2"/>
            <body name="box" pos="0 0 0.02"><freejoint/>
            <geom type="box" size="0.02 0.02 0.02" mass="0.1" friction="0.2"/></body></worldbody></mujoco>"#;
        let model = MjModel::from_xml_string(xml).unwrap();
        let mut data = MjData::new(&model);
        // Let it settle onto the floor first, then push it.
        for _ in 0..300 {
            data.step();
        }
        data.qvel_mut()[0] = 1.0;
        let mut rec = ContactRecorder::new(&model);
        let mut states = Vec::new();
        for _ in 0..200 {
            let t = data.time();
            // The recorder sees the state at the step's start.
            states.push((t, data.qvel()[0], data.qpos()[0]));
            data.step();
            rec.record(&data, t);
        }
        let events = rec.finish();
        // Settling onto the floor may register a gentle touch, never a strike.
        assert!(
            events.impacts.iter().all(|i| i.approach_speed < 0.1),
            "{:?}",
            events.impacts
        );
        // Box-plane contacts flicker while sliding: MuJoCo's box-plane pair comes and goes for a
        // few steps, so the slide may be split into several sustained contacts.
        // (Steps right after a re-contact belong to its impact, not to the track.)
        let tracked: usize = events.sustained.iter().map(|s| s.track.len()).sum();
        assert!(tracked > 50, "the slide is tracked: {tracked} steps");
        let state_at = |t: f64| {
            states
                .iter()
                .find(|s| s.0 == t)
                .copied()
                .expect("a step at that time")
        };
        // Every contact point of every step slips at the box's speed (within its small pitching).
        assert!(events.samples.len() > 200);
        for sample in &events.samples {
            let (_, v, _) = state_at(sample.t);
            assert!(
                (sample.tangential_speed - v.abs()).abs() < 0.05,
                "t {}: {} vs {v}",
                sample.t,
                sample.tangential_speed
            );
        }
        for slide in &events.sustained {
            for &(t, force, slip, _) in &slide.track {
                let (_, v, _) = state_at(t);
                assert!(
                    (slip - v.abs()).abs() < 0.05,
                    "t {t}: slip {slip} vs speed {v}"
                );
                assert!(force < 3.0, "t {t}: {force} N for a 1 N box");
            }
            let moved = state_at(slide.track.last().unwrap().0).2 - state_at(slide.track[0].0).2;
            assert!(
                (slide.slip_distance() - moved).abs() < 0.1 * moved + 1e-4,
                "{} vs {moved}",
                slide.slip_distance()
            );
        }
        // Over the whole slide the floor carries the box's weight: the normal impulse of all
        // contact samples is m g T.
        let impulse: f64 = events
            .samples
            .iter()
            .map(|c| c.normal_force * events.timestep)
            .sum();
        assert!(
            (impulse - 0.1 * 9.81 * 0.2).abs() < 0.1 * 0.196,
            "normal impulse {impulse} N s vs 0.196"
        );
    }
}
