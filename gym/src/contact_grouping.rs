//! The contact-event stream's grouping, engine-neutral: a physics backend hands over each
//! step's contact points as [`ContactSample`]s, and [`ContactGrouper`] groups them into
//! impacts (a strike: onset, impulse, approach speed, place) and sustained contacts (resting,
//! pressing, sliding: normal force and slip speed over time). What only the engine knows at an
//! impact's onset (the mass the impact meets, the place in each body's frame) it asks through
//! [`ImpactProbe`].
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
//!
//! Frames: positions and normals in the world frame; a sample's normal points from `body1` to
//! `body2`, and its `normal_speed` is the approach along it (negative: separating).

use crate::episode::{ContactEvents, ContactSample, Impact, SustainedContact};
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

/// What the grouper asks the engine about the state of the step it groups, at an impact's
/// onset.
pub trait ImpactProbe {
    /// The mass an impact at `point` along `normal` between the two bodies meets, kg (infinite
    /// where neither can move).
    fn effective_mass(&mut self, bodies: (u16, u16), point: [f64; 3], normal: [f64; 3]) -> f64;

    /// The world point `point` in `body`'s frame.
    fn local(&self, body: u16, point: [f64; 3]) -> [f64; 3];
}

/// A world point in the frame of a body at pose (position, row-major rotation matrix mapping
/// body to world): R^T (p - x).
pub fn to_body_frame(pose: &([f64; 3], [f64; 9]), world: [f64; 3]) -> [f64; 3] {
    let (x, m) = pose;
    let d = [0, 1, 2].map(|k| world[k] - x[k]);
    [0, 1, 2].map(|c| m[c] * d[0] + m[3 + c] * d[1] + m[6 + c] * d[2])
}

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

/// The name the contact events give body `index`: its own, or `body{index}` if it has none.
pub fn body_label(name: &str, index: usize) -> String {
    if name.is_empty() {
        format!("body{index}")
    } else {
        name.to_string()
    }
}

/// The name the contact events give geom `index` of the body labelled `body`: its own, or
/// `{body}#{index}` if it has none.
pub fn geom_label(name: &str, body: &str, index: usize) -> String {
    if name.is_empty() {
        format!("{body}#{index}")
    } else {
        name.to_string()
    }
}

/// Groups one episode's contact samples, step by step.
#[derive(Debug)]
pub struct ContactGrouper {
    events: ContactEvents,
    open: HashMap<PairKey, Run>,
    pairs: HashMap<PairKey, PairStep>,
    step: u64,
}

impl ContactGrouper {
    /// A grouper for a scene of these body and geom names, stepped every `timestep` s.
    pub fn new(bodies: Vec<String>, geoms: Vec<String>, timestep: f64) -> Self {
        ContactGrouper {
            events: ContactEvents {
                bodies,
                geoms,
                timestep,
                ..Default::default()
            },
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

    /// Groups the contacts of the step that just ran, all at time `t` (the time of the state
    /// they were computed from), asking `probe` at each impact's onset; every sample is kept in
    /// the events too.
    pub fn step(
        &mut self,
        t: f64,
        samples: impl IntoIterator<Item = ContactSample>,
        probe: &mut dyn ImpactProbe,
    ) {
        self.step += 1;
        self.pairs.clear();
        for c in samples {
            let (force, depth, slip) = (c.normal_force, c.depth, c.tangential_speed);
            let entry = self.pairs.entry((c.geom1, c.geom2)).or_insert(PairStep {
                body1: c.body1,
                body2: c.body2,
                force: 0.0,
                weighted_position: [0.0; 3],
                first_position: c.position,
                normal: c.normal,
                depth: 0.0,
                approach: f64::NEG_INFINITY,
                slip_weighted: 0.0,
                slip_max: 0.0,
            });
            entry.force += force;
            for k in 0..3 {
                entry.weighted_position[k] += force * c.position[k];
            }
            entry.depth = entry.depth.max(depth);
            entry.approach = entry.approach.max(c.normal_speed);
            entry.slip_weighted += force * slip;
            entry.slip_max = entry.slip_max.max(slip);
            self.events.samples.push(c);
        }
        let dt = self.events.timestep;
        let step = self.step;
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
                    let impact = Impact {
                        onset: t - lead,
                        body1: p.body1,
                        body2: p.body2,
                        geom1: key.0,
                        geom2: key.1,
                        impulse: 0.0,
                        approach_speed: p.approach,
                        peak_force: 0.0,
                        effective_mass: probe.effective_mass(
                            (p.body1, p.body2),
                            position,
                            p.normal,
                        ),
                        position,
                        normal: p.normal,
                        local1: probe.local(p.body1, position),
                        local2: probe.local(p.body2, position),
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

    fn close(&mut self, run: Run) {
        if let Some(open) = run.impact {
            self.events.impacts.push(open.impact);
        }
        if run.sustained.track.len() >= SUSTAINED_MIN_STEPS {
            self.events.sustained.push(run.sustained);
        }
    }

    /// Closes every open contact and returns the episode's events, impacts in onset order; the
    /// grouper is ready for the next episode.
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

    /// An engine that says every impact meets 40 g, and places points 1 m above each body.
    struct Fixed;

    impl ImpactProbe for Fixed {
        fn effective_mass(&mut self, _: (u16, u16), _: [f64; 3], _: [f64; 3]) -> f64 {
            0.04
        }

        fn local(&self, body: u16, p: [f64; 3]) -> [f64; 3] {
            [p[0], p[1], p[2] - 1.0 - f64::from(body)]
        }
    }

    fn sample(t: f64, force: f64, approach: f64, depth: f64) -> ContactSample {
        ContactSample {
            t,
            body1: 0,
            body2: 1,
            geom1: 0,
            geom2: 1,
            position: [0.1, 0.2, 0.0],
            normal: [0.0, 0.0, 1.0],
            normal_force: force,
            depth,
            normal_speed: approach,
            tangential_speed: 0.0,
        }
    }

    /// A strike at 1 m/s: the impact takes the force of its compression and restitution (until
    /// the approach has stopped and the force rises again), starts a step's fraction early by
    /// its depth, asks the engine for its mass and frames; what the pair carries after is a
    /// sustained contact of the remaining steps. Every sample is kept.
    #[test]
    fn a_strike_is_one_impact_then_the_rest_is_a_sustained_contact() {
        let dt = 0.002;
        let mut g = ContactGrouper::new(
            vec!["a".into(), "b".into()],
            vec!["a".into(), "b".into()],
            dt,
        );
        let steps = [
            (10.0, 1.0, 0.0005),
            (5.0, 0.05, 0.0),
            (6.0, 0.0, 0.0),
            (6.0, 0.0, 0.0),
            (6.0, 0.0, 0.0),
            (6.0, 0.0, 0.0),
            (6.0, 0.0, 0.0),
        ];
        for (k, &(force, approach, depth)) in steps.iter().enumerate() {
            let t = k as f64 * dt;
            g.step(t, [sample(t, force, approach, depth)], &mut Fixed);
        }
        let events = g.finish();
        assert_eq!(events.samples.len(), steps.len());
        assert_eq!(events.impacts.len(), 1, "{:?}", events.impacts);
        let i = &events.impacts[0];
        assert!((i.impulse - 15.0 * dt).abs() < 1e-12, "{}", i.impulse);
        assert_eq!(
            (i.approach_speed, i.peak_force, i.effective_mass),
            (1.0, 10.0, 0.04)
        );
        assert!((i.onset + 0.0005).abs() < 1e-12, "onset {}", i.onset);
        assert_eq!(i.local2, [0.1, 0.2, -2.0]);
        assert_eq!(events.sustained.len(), 1);
        let s = &events.sustained[0];
        assert_eq!(s.track.len(), steps.len() - 2);
        assert!((s.end - steps.len() as f64 * dt).abs() < 1e-12);
        // The grouper starts afresh for the next episode.
        assert!(g.finish().samples.is_empty());
    }

    /// A touch slower than the impact speed is no impact; too short a run is no sustained
    /// contact either.
    #[test]
    fn a_slow_brief_touch_is_neither_an_impact_nor_a_sustained_contact() {
        let mut g = ContactGrouper::new(
            vec!["a".into(), "b".into()],
            vec!["a".into(), "b".into()],
            0.002,
        );
        for k in 0..SUSTAINED_MIN_STEPS - 1 {
            let t = k as f64 * 0.002;
            g.step(t, [sample(t, 1.0, 0.5 * IMPACT_MIN_SPEED, 0.0)], &mut Fixed);
        }
        let events = g.finish();
        assert!(events.impacts.is_empty() && events.sustained.is_empty());
        assert_eq!(events.samples.len(), SUSTAINED_MIN_STEPS - 1);
    }
}
