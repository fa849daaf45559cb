//! The contact-event stream: every contact of every physics step, and its grouping into
//! impacts (a strike: onset, impulse, approach speed, place) and sustained contacts (resting,
//! pressing, sliding: normal force and slip speed over time).
//!
//! Contacts are matched across steps by geom pair. A pair that appears with an approach speed
//! of at least [`IMPACT_MIN_SPEED`] starts an impact whose impulse integrates the normal force
//! over its compression and restitution: until the approach has stopped
//! ([`COMPRESSED_FRACTION`]) and the force has stopped falling, the pair separates, or
//! [`IMPACT_WINDOW`] has passed. What the pair carries after that is the load of a body at
//! rest or pressed (a shaft bent onto the board, a ball held by its taut rope), not momentum the
//! impact exchanged: counted in the impact, it would make impulses of 5-40 times the 2 m v
//! bound. Whatever remains of a run of at least [`SUSTAINED_MIN_STEPS`] steps is a sustained
//! contact.

use aurl_gym::{ContactEvents, ContactSample, Impact, SustainedContact};
use aurl_sound::to_body_frame;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::traits::ModelType;
use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Vector3};
use std::collections::HashMap;

/// Slowest approach that counts as a strike, m/s. Gentler touches start sustained contacts.
pub const IMPACT_MIN_SPEED: f64 = 0.05;
/// How long after its onset an impact's force is counted as the impact, s. Longer than the
/// stiffest contact's duration here (2-3 solref time constants of 4-10 ms), short enough that a
/// body coming to rest adds little of its weight to the impulse.
pub const IMPACT_WINDOW: f64 = 0.02;
/// The compression is over once the approach speed has fallen below this fraction of the
/// onset's: a critically damped contact comes to rest without its approach ever reversing.
pub const COMPRESSED_FRACTION: f64 = 0.1;
/// Shortest run of steps, after any impact, kept as a sustained contact.
pub const SUSTAINED_MIN_STEPS: usize = 5;
/// Steps a pair may vanish and still be the same contact: box-box contacts flicker while one
/// body presses or slides on another. A pair that comes back after such a gap approaching at
/// [`IMPACT_MIN_SPEED`] or more is a new impact within the same sustained contact.
pub const MAX_GAP_STEPS: u64 = 2;

type PairKey = (u16, u16);

/// A geom pair's contact points in one step, summed.
#[derive(Clone, Copy, Debug)]
struct PairStep {
    body1: u16,
    body2: u16,
    force: f64,
    weighted_position: [f64; 3],
    first_position: [f64; 3],
    normal: [f64; 3],
    depth: f64,
    approach: f64,
    slip_weighted: f64,
    slip_max: f64,
}

impl PairStep {
    fn position(&self) -> [f64; 3] {
        if self.force > 0.0 {
            self.weighted_position.map(|p| p / self.force)
        } else {
            self.first_position
        }
    }

    fn slip(&self) -> f64 {
        if self.force > 0.0 {
            self.slip_weighted / self.force
        } else {
            self.slip_max
        }
    }
}

/// An impact still taking force.
#[derive(Clone, Debug)]
struct OpenImpact {
    impact: Impact,
    /// When [`IMPACT_WINDOW`] ends, s.
    window_end: f64,
    /// The approach has stopped: the force falls as the bodies part or come to rest.
    restituting: bool,
    last_force: f64,
}

#[derive(Clone, Debug)]
struct Run {
    last_step: u64,
    impact: Option<OpenImpact>,
    sustained: SustainedContact,
}

/// Records the contacts of each step of one episode.
#[derive(Debug)]
pub struct ContactRecorder {
    events: ContactEvents,
    geom_body: Vec<u16>,
    /// Bodies welded to the world (the work cell).
    static_body: Vec<bool>,
    /// Normal force between the work cell and moving bodies in the last step, N.
    last_cell_force: f64,
    open: HashMap<PairKey, Run>,
    pairs: HashMap<PairKey, PairStep>,
    step: u64,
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
        let name = |kind, id: usize| model.id_to_name(kind, id).map(str::to_string);
        let bodies: Vec<String> = (0..model.nbody() as usize)
            .map(|b| name(MjtObjBase::mjOBJ_BODY, b).unwrap_or_else(|| format!("body{b}")))
            .collect();
        let geom_body: Vec<u16> = model.geom_bodyid().iter().map(|&b| b as u16).collect();
        let geoms = (0..model.ngeom() as usize)
            .map(|g| {
                name(MjtObjBase::mjOBJ_GEOM, g)
                    .unwrap_or_else(|| format!("{}#{g}", bodies[geom_body[g] as usize]))
            })
            .collect();
        let static_body = model.body_weldid().iter().map(|&w| w == 0).collect();
        let events = ContactEvents {
            bodies,
            geoms,
            timestep: model.opt().timestep,
            ..Default::default()
        };
        Self {
            events,
            geom_body,
            static_body,
            last_cell_force: 0.0,
            open: HashMap::new(),
            pairs: HashMap::new(),
            step: 0,
        }
    }

    /// Starts a new episode (keeps the name tables).
    pub fn clear(&mut self) {
        self.events.samples.clear();
        self.events.impacts.clear();
        self.events.sustained.clear();
        self.open.clear();
        self.step = 0;
    }

    /// Records the contacts found by the step that just ran; `t` is the time of the state they
    /// were computed from (the step's start).
    pub fn record<M: ModelType>(&mut self, data: &MjData<M>, t: f64) {
        self.step += 1;
        self.pairs.clear();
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
            self.events.samples.push(ContactSample {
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
            let entry = self
                .pairs
                .entry((g1 as u16, g2 as u16))
                .or_insert(PairStep {
                    body1,
                    body2,
                    force: 0.0,
                    weighted_position: [0.0; 3],
                    first_position: c.pos,
                    normal,
                    depth: 0.0,
                    approach: f64::NEG_INFINITY,
                    slip_weighted: 0.0,
                    slip_max: 0.0,
                });
            entry.force += force;
            for k in 0..3 {
                entry.weighted_position[k] += force * c.pos[k];
            }
            entry.depth = entry.depth.max(depth);
            entry.approach = entry.approach.max(-along);
            entry.slip_weighted += force * slip;
            entry.slip_max = entry.slip_max.max(slip);
        }
        let dt = self.events.timestep;
        let step = self.step;
        let mut inertia = None;
        // Taken out and put back so that its allocation is reused step after step.
        let mut pairs = std::mem::take(&mut self.pairs);
        for (key, p) in pairs.drain() {
            let continuing = self
                .open
                .get(&key)
                .is_some_and(|r| r.last_step + 1 + MAX_GAP_STEPS >= step);
            let mut new_impact = |p: &PairStep| {
                (p.approach >= IMPACT_MIN_SPEED).then(|| {
                    let lead = (p.depth / p.approach).clamp(0.0, dt);
                    let position = p.position();
                    let local = |body: u16| {
                        let pose = (data.xpos()[body as usize], data.xmat()[body as usize]);
                        to_body_frame(&pose, position)
                    };
                    let impact = Impact {
                        onset: t - lead,
                        body1: p.body1,
                        body2: p.body2,
                        geom1: key.0,
                        geom2: key.1,
                        impulse: 0.0,
                        approach_speed: p.approach,
                        peak_force: 0.0,
                        effective_mass: effective_mass(
                            data,
                            &mut inertia,
                            (p.body1, p.body2),
                            position,
                            p.normal,
                        ),
                        position,
                        normal: p.normal,
                        local1: local(p.body1),
                        local2: local(p.body2),
                    };
                    OpenImpact {
                        impact,
                        window_end: t - lead + IMPACT_WINDOW,
                        restituting: false,
                        last_force: 0.0,
                    }
                })
            };
            if continuing {
                let run = self.open.get_mut(&key).expect("checked");
                if run.last_step + 1 < step && run.impact.is_none() {
                    run.impact = new_impact(&p);
                }
            } else {
                if let Some(run) = self.open.remove(&key) {
                    self.close(run);
                }
                let impact = new_impact(&p);
                let sustained = SustainedContact {
                    body1: p.body1,
                    body2: p.body2,
                    geom1: key.0,
                    geom2: key.1,
                    start: t,
                    end: t,
                    track: Vec::new(),
                };
                self.open.insert(
                    key,
                    Run {
                        last_step: step,
                        impact,
                        sustained,
                    },
                );
            }
            let run = self.open.get_mut(&key).expect("inserted above");
            run.last_step = step;
            let mut in_impact = false;
            if let Some(open) = &mut run.impact {
                let over = t >= open.window_end || (open.restituting && p.force >= open.last_force);
                if over {
                    let done = run.impact.take().expect("checked");
                    self.events.impacts.push(done.impact);
                } else {
                    open.impact.impulse += p.force * dt;
                    open.impact.peak_force = open.impact.peak_force.max(p.force);
                    open.restituting |=
                        p.approach < COMPRESSED_FRACTION * open.impact.approach_speed;
                    open.last_force = p.force;
                    in_impact = true;
                }
            }
            if !in_impact {
                if run.sustained.track.is_empty() {
                    run.sustained.start = t;
                }
                run.sustained.end = t + dt;
                run.sustained
                    .track
                    .push((t, p.force, p.slip(), p.position()));
            }
        }
        self.pairs = pairs;
        let stale: Vec<Run> = self
            .open
            .extract_if(|_, r| r.last_step + MAX_GAP_STEPS < step)
            .map(|(_, r)| r)
            .collect();
        for run in stale {
            self.close(run);
        }
    }

    /// Normal force the work cell took from moving bodies in the last recorded step, N.
    pub fn last_cell_force(&self) -> f64 {
        self.last_cell_force
    }

    fn close(&mut self, run: Run) {
        if let Some(open) = run.impact {
            self.events.impacts.push(open.impact);
        }
        if run.sustained.track.len() >= SUSTAINED_MIN_STEPS {
            self.events.sustained.push(run.sustained);
        }
    }

    /// Closes every open contact and returns the episode's events, impacts in onset order.
    pub fn finish(&mut self) -> ContactEvents {
        let open: Vec<Run> = self.open.drain().map(|(_, r)| r).collect();
        for run in open {
            self.close(run);
        }
        let mut events = self.events.clone();
        events.impacts.sort_by(|a, b| {
            a.onset
                .total_cmp(&b.onset)
                .then(a.geom1.cmp(&b.geom1))
                .then(a.geom2.cmp(&b.geom2))
        });
        events.sustained.sort_by(|a, b| {
            a.start
                .total_cmp(&b.start)
                .then(a.geom1.cmp(&b.geom1))
                .then(a.geom2.cmp(&b.geom2))
        });
        self.clear();
        events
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
