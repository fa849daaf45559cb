//! The contact-sound model: contact events in, multi-channel contact-microphone audio out.
//!
//! - Impacts become audio-rate Hertz force pulses (duration from the pair's reduced mass,
//!   radius and moduli and the approach speed; area = the simulated impulse), placed at their
//!   onset inside the physics step ([`excitation`]).
//! - Structures ring as modes ([`modal`]): the boards and the box top as simply supported
//!   plates whose mode shapes at the strike and at the microphone set each mode's gain; the
//!   rattle's shell as one of its wall panels; the swatter's blade; the tambourine's frame and
//!   jingles from measured frequencies. Each decays by its loss factor.
//! - A bending wave carries each strike to each microphone glued to the struck plate: it
//!   arrives after distance / group speed (at the pulse's frequency) and spreads as
//!   1 / sqrt(k r) with the material's loss on the way, so two microphones encode the strike's
//!   place by time difference and level ratio.
//! - Beads and jingles are simulated bodies; what is too costly to simulate (a real rattle's
//!   other beads, bead-bead contacts, a jingle pair's chatter) is drawn around each simulated
//!   impact (PhISEM-like stochastic events, see the task files).
//! - Sliding contacts make friction noise from a surface profile read at the slip speed.
//! - Microphones on the tool hear the arm's gears, rising with joint speed.
//! - [`sensor`]: the piezo's high-pass and resonance, gain, noise floor, 16-bit quantisation,
//!   clipping.
//!
//! The parameters are data (`assets/ur10_urdf/sound/`), with units and sources there.
//!
//! Nothing here knows a physics engine: a backend describes its scene once ([`SoundScene`]:
//! bodies, their poses at the reference state, the microphone sites) and hands over its
//! contacts as `aurl_gym`'s [`ContactEvents`], in the frame conventions [`SoundScene`] states.
//! The MuJoCo backend (`aurl-sim`) is one such backend.

pub mod excitation;
pub mod knobs;
pub mod modal;
pub mod overrides;
pub mod params;
mod scene;
pub mod sensor;

use aurl_gym::contact_grouping::to_body_frame;
pub use overrides::SoundOverride;
pub use params::{SoundParams, StrikeBodies};
pub use scene::{SceneBody, SceneSite, SoundScene};

use aurl_gym::{Assets, Audio, ContactEvents, JointLog, TaskId};
use excitation::{SurfaceProfile, half_sine_impulses, hertz_duration, reduced};
use modal::{Drive, ModalBank, Mode, bending_group_speed, plate_kappa, plate_modes};
use params::{Material, StructureKind, TaskSound, matches};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::PathBuf;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SoundError {
    /// A parameter file that could not be read.
    #[error("asset {}: {error}", path.display())]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("asset {}: {error}", path.display())]
    Format {
        path: PathBuf,
        error: toml::de::Error,
    },
    /// Parameters, a scene or events the model cannot take, each named.
    #[error("sound model: {0}")]
    Invalid(String),
}

/// The microphone on a wall that joins a plate's edge hears the plate's motion near the joint:
/// taken this far in from the edge, m (est.). A simply supported plate's edge itself does not
/// move.
const EDGE_INSET: f64 = 0.02;
/// Nearer than this, the bending wave's spreading is that of the drive point itself, m.
const NEAR_FIELD: f64 = 0.01;
/// Where on the friction profile a drag starting at plate point (u, v) begins reading, per
/// metre of v, m: longer than any plate side, so that the plate's rows read different stretches.
const PROFILE_ROW_M: f64 = 7.0;
/// Length of the pieces a sliding contact is cut into, each with its own place, s.
const FRICTION_CHUNK: f64 = 0.05;
/// A synthesized part below this level is silence, dB re full scale: 14 dB under the 16-bit
/// converter's smallest step.
const SILENCE_DBFS: f64 = -110.0;
/// The drives of each (plate structure, listener) bank: start sample, impulses, gains.
type PlateDrives = BTreeMap<(usize, usize), Vec<(usize, Vec<f32>, Vec<f32>)>>;

/// The listener key of the microphones that hear a plate through another structure.
const SHARED: usize = usize::MAX;
/// Samples between updates of the arm's speed in the gear-sound synthesis.
const ROBOT_BLOCK: usize = 32;

impl SoundParams {
    /// Reads the task's sound file with the shared sensor and materials from `assets`.
    pub fn load(assets: &Assets, task: TaskId) -> Result<Self, SoundError> {
        let text = |path: &str| {
            assets.read_text(path).map_err(|error| SoundError::Read {
                path: assets.path_of(path),
                error,
            })
        };
        fn parse<T: serde::de::DeserializeOwned>(
            assets: &Assets,
            path: &str,
            text: &str,
        ) -> Result<T, SoundError> {
            toml::from_str(text).map_err(|error| SoundError::Format {
                path: assets.path_of(path),
                error,
            })
        }
        let (sensor_path, materials_path) = ("sound/sensor.toml", "sound/materials.toml");
        let task_path = task.sound_file();
        let sensor: params::Sensor = parse(assets, sensor_path, &text(sensor_path)?)?;
        let materials: BTreeMap<String, Material> =
            parse(assets, materials_path, &text(materials_path)?)?;
        let task: TaskSound = parse(assets, &task_path, &text(&task_path)?)?;
        Ok(SoundParams {
            sensor: task.sensor.apply(&sensor),
            materials,
            task,
        })
    }
}

impl SoundParams {
    /// The task's parameters from `assets`, with `overrides` applied where there are some.
    pub fn resolve(
        assets: &Assets,
        task: TaskId,
        overrides: Option<&SoundOverride>,
    ) -> Result<Self, SoundError> {
        let params = SoundParams::load(assets, task)?;
        match overrides {
            Some(o) => o.apply(&params),
            None => Ok(params),
        }
    }

    /// What a dataset records of the task's sound: its parameters (overrides applied) with
    /// their hash.
    pub fn describe(
        assets: &Assets,
        task: TaskId,
        overrides: Option<&SoundOverride>,
    ) -> Result<serde_json::Value, SoundError> {
        let params = SoundParams::resolve(assets, task, overrides)?;
        let text = serde_json::to_string(&params).unwrap_or_default();
        Ok(serde_json::json!({
            "params_fnv1a64": format!("{:016x}", fnv1a64(&text)),
            "params": params,
        }))
    }
}

impl StrikeBodies {
    /// The strikes of `task`, from its sound file in `assets`.
    pub fn of(assets: &Assets, task: TaskId) -> Result<Self, SoundError> {
        Ok(SoundParams::load(assets, task)?.task.strikes)
    }

    /// A simulated episode's contact summary, counting as strikes the impacts on the bodies
    /// the task's sound file names: `loaded`'s, if they are the episode's task's, else read
    /// from `assets`. `None` without contacts, or where the file cannot be read (logged).
    pub fn summarize(
        loaded: Option<(TaskId, &StrikeBodies)>,
        assets: &Assets,
        episode: &aurl_gym::Episode,
    ) -> Option<aurl_gym::ContactSummary> {
        let contacts = episode.contacts.as_ref()?;
        let read;
        let strikes = match loaded {
            Some((task, strikes)) if task == episode.task => strikes,
            _ => match StrikeBodies::of(assets, episode.task) {
                Ok(strikes) => {
                    read = strikes;
                    &read
                }
                Err(e) => {
                    tracing::warn!("no contact summary: {e}");
                    return None;
                }
            },
        };
        Some(contacts.summary(|name| strikes.contains(name), episode.timing.program_end))
    }
}

#[derive(Clone, Debug)]
enum Shape {
    Plate {
        kappa: f64,
        size: [f64; 2],
        axes: [usize; 2],
        /// (m, n) of each mode, in the order of `modes`.
        orders: Vec<(u32, u32)>,
        /// Mass per area, kg/m^2.
        areal_mass: f64,
        /// Total loss factor: the material's and the mounting's.
        loss_factor: f64,
    },
    Modes {
        weights: Vec<f64>,
        modal_mass: f64,
        hit_detune: f64,
        /// Fixed detuning factor of each part (body index).
        part_factor: BTreeMap<usize, f64>,
    },
}

#[derive(Clone, Debug)]
struct Structure {
    name: String,
    material: Material,
    contact_radius: f64,
    coupling: f64,
    /// The body whose frame the plate geometry is given in.
    body: usize,
    modes: Vec<Mode>,
    shape: Shape,
}

impl Structure {
    /// Mass-normalised shape of every mode at plate point `uv`, 1/sqrt(kg).
    fn plate_shapes(&self, uv: [f64; 2]) -> Vec<f64> {
        match &self.shape {
            Shape::Plate {
                size,
                orders,
                areal_mass,
                ..
            } => {
                let scale = 2.0 / (areal_mass * size[0] * size[1]).sqrt();
                orders
                    .iter()
                    .map(|&(m, n)| {
                        let shape = scale
                            * (f64::from(m) * PI * uv[0] / size[0]).sin()
                            * (f64::from(n) * PI * uv[1] / size[1]).sin();
                        // On a nodal line sin(k pi) leaves rounding residue (1e-16); two of them
                        // multiply into gains whose products with small forces are subnormal
                        // floats, which made the resonators several times slower. Exactly zero.
                        if shape.abs() < 1e-9 * scale {
                            0.0
                        } else {
                            shape
                        }
                    })
                    .collect()
            }
            Shape::Modes { .. } => Vec::new(),
        }
    }

    /// A point in the body's frame, on the plate (clamped `inset` inside its edges), and how
    /// far the point is from the plate.
    fn plate_point(&self, local: [f64; 3], inset: f64) -> Option<([f64; 2], f64)> {
        let Shape::Plate { size, axes, .. } = &self.shape else {
            return None;
        };
        let mut uv = [0.0; 2];
        let mut off2 = 0.0;
        for k in 0..2 {
            let u = local[axes[k]] + size[k] / 2.0;
            uv[k] = u.clamp(inset.min(size[k] / 2.0), size[k] - inset.min(size[k] / 2.0));
            off2 += (u - uv[k]).powi(2);
        }
        let normal_axis = 3 - axes[0] - axes[1];
        off2 += local[normal_axis].powi(2);
        Some((uv, off2.sqrt()))
    }
}

#[derive(Clone, Debug)]
struct Microphone {
    site: String,
    structure: usize,
    /// Where its structure's plate carries the wave to it, and the rest of the path, m.
    plate_point: Option<([f64; 2], f64)>,
    /// Mode shapes of its structure at `plate_point`.
    shapes: Vec<f64>,
    /// The modes of its structure it hears: those without a nodal line through it.
    audible: Vec<usize>,
    /// Mounted on a moving body (the tool): it hears the arm.
    on_tool: bool,
    /// Its sensitivity against the sensor's, dB.
    gain_db: f64,
}

/// One struck structure at one moment: from a simulated impact or drawn around one.
#[derive(Clone, Copy, Debug)]
struct Hit {
    structure: usize,
    body: usize,
    local: Option<[f64; 3]>,
    onset: f64,
    impulse: f64,
    tau: f64,
}

/// A task's sound model, bound to its scene's description (body indices and poses, microphone
/// sites).
pub struct SoundModel {
    params: SoundParams,
    sample_rate: f64,
    structures: Vec<Structure>,
    body_names: Vec<String>,
    body_structures: Vec<Vec<usize>>,
    /// Plane-strain modulus and radius of each body that strikes without ringing.
    body_striker: Vec<Option<(f64, f64)>>,
    body_chatters: Vec<bool>,
    /// Pose of each body at the model's reference state: position and row-major rotation.
    body_pose: Vec<([f64; 3], [f64; 9])>,
    mics: Vec<Microphone>,
    /// Friction profile of each structure that makes friction noise.
    profiles: BTreeMap<usize, SurfaceProfile>,
}

/// The surface velocity at each microphone before the sensor, m/s, and the digitised audio.
pub struct Rendering {
    pub velocity: Vec<Vec<f32>>,
    pub audio: Audio,
    /// Samples per channel that clipped.
    pub clipped: Vec<usize>,
}

fn sound_error(reason: impl Into<String>) -> SoundError {
    SoundError::Invalid(reason.into())
}

fn axis_index(name: &str) -> Result<usize, SoundError> {
    match name {
        "x" => Ok(0),
        "y" => Ok(1),
        "z" => Ok(2),
        other => Err(sound_error(format!(
            "plate axis {other:?}: expected \"x\", \"y\" or \"z\""
        ))),
    }
}

fn positive(name: &str, value: f64) -> Result<f64, SoundError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(sound_error(format!(
            "{name} must be positive and finite, not {value}"
        )))
    }
}

impl SoundModel {
    /// Binds `params` to `scene`: every body, site and material they name must exist.
    pub fn new(
        scene: &SoundScene,
        params: SoundParams,
        sample_rate: f64,
    ) -> Result<Self, SoundError> {
        let nbody = scene.bodies.len();
        let body_names: Vec<String> = scene.bodies.iter().map(|b| b.name.clone()).collect();
        let is_static: Vec<bool> = scene.bodies.iter().map(|b| b.fixed).collect();
        let body_pose: Vec<([f64; 3], [f64; 9])> = (0..nbody).map(|b| scene.pose(b)).collect();
        if let Some(site) = scene.sites.iter().find(|s| s.body >= nbody) {
            return Err(sound_error(format!(
                "site {:?} is on body {} of a scene of {nbody}",
                site.name, site.body
            )));
        }
        let material = |name: &str| {
            params
                .materials
                .get(name)
                .cloned()
                .ok_or_else(|| sound_error(format!("unknown material {name:?}")))
        };
        let bodies_matching = |patterns: &[String], what: &str| {
            let found: Vec<usize> = (0..nbody)
                .filter(|&b| patterns.iter().any(|p| matches(p, &body_names[b])))
                .collect();
            if found.is_empty() {
                Err(sound_error(format!(
                    "{what}: no body of the scene matches {patterns:?}"
                )))
            } else {
                Ok(found)
            }
        };
        let mut structures = Vec::new();
        let mut body_structures = vec![Vec::new(); nbody];
        for (index, s) in params.task.structures.iter().enumerate() {
            let what = format!("structure {:?}", s.name);
            if params.task.structures[..index]
                .iter()
                .any(|o| o.name == s.name)
            {
                return Err(sound_error(format!("{what} is defined twice")));
            }
            let mat = material(&s.material)?;
            positive(&format!("{what}: material loss_factor"), mat.loss_factor)?;
            let bodies = bodies_matching(&s.bodies, &what)?;
            for &b in &bodies {
                body_structures[b].push(index);
            }
            let (modes, shape) = match &s.kind {
                StructureKind::Plate {
                    size_m,
                    thickness_m,
                    axes,
                    max_frequency_hz,
                    mounting_loss_factor,
                } => {
                    if bodies.len() != 1 {
                        return Err(sound_error(format!(
                            "{what}: a plate is one body; {:?} match {}",
                            s.bodies,
                            bodies.len()
                        )));
                    }
                    let axes = [axis_index(&axes[0])?, axis_index(&axes[1])?];
                    if axes[0] == axes[1] {
                        return Err(sound_error(format!("{what}: its two axes are the same")));
                    }
                    for v in [size_m[0], size_m[1], *thickness_m, *max_frequency_hz] {
                        positive(&format!("{what}: size_m, thickness_m, max_frequency_hz"), v)?;
                    }
                    let kappa = plate_kappa(
                        mat.youngs_modulus_pa,
                        mat.poisson,
                        mat.density_kg_m3,
                        *thickness_m,
                    );
                    if !(*mounting_loss_factor >= 0.0 && mounting_loss_factor.is_finite()) {
                        return Err(sound_error(format!(
                            "{what}: mounting_loss_factor must be 0 or more, not {mounting_loss_factor}"
                        )));
                    }
                    let loss_factor = mat.loss_factor + mounting_loss_factor;
                    let max = max_frequency_hz.min(0.45 * sample_rate);
                    let found = plate_modes(kappa, *size_m, max);
                    let modes = found
                        .iter()
                        .map(|&(_, _, f)| Mode {
                            frequency_hz: f,
                            loss_factor,
                        })
                        .collect();
                    let shape = Shape::Plate {
                        kappa,
                        size: *size_m,
                        axes,
                        orders: found.iter().map(|&(m, n, _)| (m, n)).collect(),
                        areal_mass: mat.density_kg_m3 * thickness_m,
                        loss_factor,
                    };
                    (modes, shape)
                }
                StructureKind::Modes {
                    frequencies_hz,
                    loss_factors,
                    weights,
                    modal_mass_kg,
                    detune,
                    hit_detune,
                } => {
                    if loss_factors.len() != frequencies_hz.len()
                        || weights.len() != frequencies_hz.len()
                    {
                        return Err(sound_error(format!(
                            "{what}: {} frequencies_hz, {} loss_factors, {} weights (one each per mode)",
                            frequencies_hz.len(),
                            loss_factors.len(),
                            weights.len()
                        )));
                    }
                    for (&f, &eta) in frequencies_hz.iter().zip(loss_factors) {
                        positive(&format!("{what}: frequencies_hz"), f)?;
                        positive(&format!("{what}: loss_factors"), eta)?;
                    }
                    positive(&format!("{what}: modal_mass_kg"), *modal_mass_kg)?;
                    // Each part's detuning is fixed: drawn from its name, so the instrument is
                    // the same in every episode.
                    let part_factor = bodies
                        .iter()
                        .map(|&b| {
                            let mut rng = ChaCha8Rng::seed_from_u64(fnv1a64(&body_names[b]));
                            let d = if *detune > 0.0 {
                                rng.random_range(-*detune..*detune)
                            } else {
                                0.0
                            };
                            (b, 1.0 + d)
                        })
                        .collect();
                    let modes = frequencies_hz
                        .iter()
                        .zip(loss_factors)
                        .map(|(&f, &eta)| Mode {
                            frequency_hz: f,
                            loss_factor: eta,
                        })
                        .collect();
                    let shape = Shape::Modes {
                        weights: weights.clone(),
                        modal_mass: *modal_mass_kg,
                        hit_detune: *hit_detune,
                        part_factor,
                    };
                    (modes, shape)
                }
            };
            structures.push(Structure {
                name: s.name.clone(),
                material: mat,
                contact_radius: s.contact_radius_m.unwrap_or(f64::INFINITY),
                coupling: s.coupling,
                body: bodies[0],
                modes,
                shape,
            });
        }
        let mut body_striker = vec![None; nbody];
        for st in &params.task.strikers {
            let mat = material(&st.material)?;
            positive("striker radius_m", st.radius_m)?;
            for b in bodies_matching(&st.bodies, "striker")? {
                body_striker[b] = Some((mat.plane_modulus(), st.radius_m));
            }
        }
        let mut body_chatters = vec![false; nbody];
        if let Some(c) = &params.task.chatter {
            let fractions_ok = c.impulse_fraction[0] >= 0.0
                && c.impulse_fraction[0] <= c.impulse_fraction[1]
                && c.impulse_fraction[1] <= 1.0;
            let nonnegative = |v: f64| v >= 0.0 && v.is_finite();
            if !(nonnegative(c.extra_events_per_impact)
                && nonnegative(c.spread_s)
                && c.place_spread_m.is_none_or(nonnegative)
                && fractions_ok)
            {
                return Err(sound_error(format!(
                    "chatter: extra_events_per_impact, spread_s and place_spread_m must be 0 or more and impulse_fraction an ordered range within [0, 1]; got {}, {}, {:?}, {:?}",
                    c.extra_events_per_impact, c.spread_s, c.place_spread_m, c.impulse_fraction
                )));
            }
            for b in bodies_matching(&c.bodies, "chatter")? {
                body_chatters[b] = true;
            }
        }
        let structure_index = |name: &str, what: &str| {
            structures
                .iter()
                .position(|s: &Structure| s.name == name)
                .ok_or_else(|| sound_error(format!("{what}: no structure named {name:?}")))
        };
        let mut mics = Vec::new();
        for m in &params.task.microphones {
            let what = format!("microphone {:?}", m.site);
            if !(m.gain_db.is_finite() && m.gain_db.abs() <= 40.0) {
                return Err(sound_error(format!(
                    "{what}: gain_db {} is not within 40 dB of the sensor's",
                    m.gain_db
                )));
            }
            let site = scene
                .site(&m.site)
                .ok_or_else(|| sound_error(format!("{what}: the scene has no such site")))?;
            let structure = structure_index(&m.structure, &what)?;
            let s = &structures[structure];
            let local = to_body_frame(&body_pose[s.body], site.position);
            let plate_point = s.plate_point(local, EDGE_INSET);
            let shapes = plate_point
                .map(|(uv, _)| s.plate_shapes(uv))
                .unwrap_or_default();
            let largest = shapes.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let audible = (0..s.modes.len())
                .filter(|&i| shapes.get(i).is_none_or(|v| v.abs() > 1e-4 * largest))
                .collect();
            let site_body = site.body;
            mics.push(Microphone {
                site: m.site.clone(),
                structure,
                plate_point,
                shapes,
                audible,
                on_tool: !is_static[site_body],
                gain_db: m.gain_db,
            });
        }
        if mics.is_empty() {
            return Err(sound_error("the task's sound file names no microphone"));
        }
        let mut profiles = BTreeMap::new();
        if let Some(f) = &params.task.friction {
            positive("friction roughness_slope", f.roughness_slope)?;
            positive("friction correlation_length_m", f.correlation_length_m)?;
            for name in &f.structures {
                let index = structure_index(name, "friction")?;
                let s = &structures[index];
                if !matches!(s.shape, Shape::Plate { .. }) || !is_static[s.body] {
                    return Err(sound_error(format!(
                        "friction: structure {name:?} must be a plate of the work cell"
                    )));
                }
                let mut rng = ChaCha8Rng::seed_from_u64(fnv1a64(name));
                profiles.insert(
                    index,
                    SurfaceProfile::new(f.roughness_slope, f.correlation_length_m, &mut rng),
                );
            }
        }
        // Checked here so that a bad sensor is an error at load, not at the first episode.
        sensor::SensorChain::new(&params.sensor, sample_rate).map_err(sound_error)?;
        Ok(Self {
            params,
            sample_rate,
            structures,
            body_names,
            body_structures,
            body_striker,
            body_chatters,
            body_pose,
            mics,
            profiles,
        })
    }

    pub fn params(&self) -> &SoundParams {
        &self.params
    }

    /// The microphones' site names, in channel order.
    pub fn channel_names(&self) -> Vec<String> {
        self.mics.iter().map(|m| m.site.clone()).collect()
    }

    /// Each structure's name and number of modes.
    pub fn mode_counts(&self) -> Vec<(String, usize)> {
        self.structures
            .iter()
            .map(|s| (s.name.clone(), s.modes.len()))
            .collect()
    }

    /// Whether impacts on body `name` ring one of the structures.
    pub fn is_structure_body(&self, name: &str) -> bool {
        self.body_names
            .iter()
            .position(|b| b == name)
            .is_some_and(|b| !self.body_structures[b].is_empty())
    }

    /// Plane-strain modulus and contact radius of body `b`: its structure's, or its striker's.
    fn contact_of(&self, b: usize) -> Option<(f64, f64)> {
        if let Some(&s) = self.body_structures[b].first() {
            let s = &self.structures[s];
            return Some((s.material.plane_modulus(), s.contact_radius));
        }
        self.body_striker[b]
    }

    /// The hits of an episode's impacts, with the stochastic ones drawn around them.
    fn hits(&self, events: &ContactEvents, rng: &mut ChaCha8Rng) -> Vec<Hit> {
        let mut hits = Vec::new();
        let chatter = self.params.task.chatter.as_ref();
        for impact in &events.impacts {
            let sides = [
                (impact.body1 as usize, impact.local1, impact.body2 as usize),
                (impact.body2 as usize, impact.local2, impact.body1 as usize),
            ];
            let (Some(c1), Some(c2)) = (self.contact_of(sides[0].0), self.contact_of(sides[0].2))
            else {
                continue;
            };
            let modulus = reduced(c1.0, c2.0);
            let radius = reduced(c1.1, c2.1);
            // The mass the impact met, the struck part's and what it drags along; the Hertz
            // pulse's length and the momentum it can carry follow from it.
            let mass = impact.effective_mass;
            let speed = impact.approach_speed.max(1e-3);
            if !(impact.impulse > 0.0 && mass.is_finite() && radius.is_finite()) {
                continue;
            }
            let tau = |speed: f64| hertz_duration(mass, radius, modulus, speed).clamp(1e-6, 0.02);
            // The pulse carries the momentum the impact exchanges, at most (1 + e) m* v with
            // e <= 1; the rest of what the recorder integrated over its window is the quasi-static
            // load of a body coming to rest or pressing, which the piezo does not hear.
            let impulse = impact.impulse.min(2.0 * mass * speed);
            // A hit lands at the impact's place moved by `offset` (in each body's frame), or,
            // without one, anywhere on the structure.
            let mut push = |onset: f64, impulse: f64, speed: f64, offset: Option<[f64; 3]>| {
                for &(body, local, _) in &sides {
                    for &s in &self.body_structures[body] {
                        hits.push(Hit {
                            structure: s,
                            body,
                            local: offset
                                .map(|d| [local[0] + d[0], local[1] + d[1], local[2] + d[2]]),
                            onset,
                            impulse,
                            tau: tau(speed),
                        });
                    }
                }
            };
            push(impact.onset, impulse, speed, Some([0.0; 3]));
            let chatters = self.body_chatters[sides[0].0] || self.body_chatters[sides[0].2];
            if let Some(c) = chatter.filter(|_| chatters) {
                let count = Poisson::new(c.extra_events_per_impact.max(1e-9))
                    .map(|p| p.sample(rng) as usize)
                    .unwrap_or(0);
                for _ in 0..count {
                    let delay = rng.random_range(0.0..c.spread_s.max(1e-9));
                    let (lo, hi) = (
                        c.impulse_fraction[0],
                        c.impulse_fraction[1].max(c.impulse_fraction[0] + 1e-9),
                    );
                    let fraction = rng.random_range(lo..hi);
                    let offset = c.place_spread_m.map(|r| {
                        let mut d = || rng.random_range(-r..=r);
                        [d(), d(), d()]
                    });
                    push(
                        impact.onset + delay,
                        impulse * fraction,
                        speed * fraction,
                        offset,
                    );
                }
            }
        }
        hits
    }

    /// The surface velocity at each microphone, m/s, `samples` long.
    pub fn mic_velocity(
        &self,
        events: &ContactEvents,
        joints: &JointLog,
        samples: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Vec<f32>>, SoundError> {
        if events.bodies.len() != self.body_names.len()
            || events
                .bodies
                .iter()
                .zip(&self.body_names)
                .any(|(a, b)| a != b)
        {
            return Err(sound_error(
                "the contact events come from another scene than the sound model's",
            ));
        }
        check_finite(events)?;
        let fs = self.sample_rate;
        let mut out = vec![vec![0.0f32; samples]; self.mics.len()];
        // Drives of each (plate structure, listener) bank: start, impulses, gains. The
        // microphones that hear a plate through another structure all hear the same.
        let mut plate_drives: PlateDrives = BTreeMap::new();
        let hits = self.hits(events, rng);
        for hit in &hits {
            let s = &self.structures[hit.structure];
            match &s.shape {
                Shape::Plate { size, .. } => {
                    let uv = match hit.local.and_then(|l| s.plate_point(l, 0.0)) {
                        Some((uv, _)) => uv,
                        None => [
                            rng.random_range(0.0..size[0]),
                            rng.random_range(0.0..size[1]),
                        ],
                    };
                    let strike_shapes = s.plate_shapes(uv);
                    let mut shared_pushed = false;
                    for (m, mic) in self.mics.iter().enumerate() {
                        let (delay, direct, gains) = self.plate_path(
                            s,
                            hit.structure,
                            uv,
                            &strike_shapes,
                            1.0 / hit.tau,
                            mic,
                        );
                        let Some((start, impulses)) = half_sine_impulses(
                            hit.onset + delay,
                            hit.tau,
                            hit.impulse,
                            fs,
                            samples,
                        ) else {
                            continue;
                        };
                        if direct > 0.0 {
                            let g = (direct * fs) as f32;
                            for (o, j) in out[m][start..].iter_mut().zip(&impulses) {
                                *o += g * j;
                            }
                        }
                        let key = (hit.structure, self.listener(hit.structure, m));
                        let shared_done = key.1 == SHARED && shared_pushed;
                        if gains.iter().any(|&g| g != 0.0) && !shared_done {
                            shared_pushed |= key.1 == SHARED;
                            plate_drives
                                .entry(key)
                                .or_default()
                                .push((start, impulses, gains));
                        }
                    }
                }
                Shape::Modes {
                    weights,
                    modal_mass,
                    hit_detune,
                    part_factor,
                } => {
                    let Some((start, impulses)) =
                        half_sine_impulses(hit.onset, hit.tau, hit.impulse, fs, samples)
                    else {
                        continue;
                    };
                    let factor = part_factor.get(&hit.body).copied().unwrap_or(1.0)
                        * if *hit_detune > 0.0 {
                            1.0 + rng.random_range(-*hit_detune..*hit_detune)
                        } else {
                            1.0
                        };
                    let mut bank = ModalBank::new(
                        s.modes.iter().map(|m| Mode {
                            frequency_hz: m.frequency_hz * factor,
                            ..*m
                        }),
                        fs,
                    );
                    let floor = self.floor(s.modes.len());
                    for (m, mic) in self.mics.iter().enumerate() {
                        let coupling = if mic.structure == hit.structure {
                            1.0
                        } else {
                            s.coupling
                        };
                        if coupling == 0.0 {
                            continue;
                        }
                        let gains: Vec<f32> = weights
                            .iter()
                            .map(|w| (coupling * w / modal_mass) as f32)
                            .collect();
                        bank.render(
                            &[Drive {
                                start,
                                impulses: &impulses,
                                gains: &gains,
                            }],
                            floor,
                            &mut out[m],
                        );
                    }
                }
            }
        }
        self.friction(events, samples, &mut out, &mut plate_drives);
        for ((structure, listener), mut drives) in plate_drives {
            drives.sort_by_key(|d| d.0);
            let views: Vec<Drive> = drives
                .iter()
                .map(|(start, impulses, gains)| Drive {
                    start: *start,
                    impulses,
                    gains,
                })
                .collect();
            let modes = &self.structures[structure].modes;
            let heard: Vec<Mode> = match self.mics.get(listener) {
                Some(mic) => mic.audible.iter().map(|&i| modes[i]).collect(),
                None => modes.clone(),
            };
            let floor = self.floor(heard.len());
            let mut bank = ModalBank::new(heard, fs);
            if listener == SHARED {
                let mut shared = vec![0.0f32; samples];
                bank.render(&views, floor, &mut shared);
                for (m, o) in out.iter_mut().enumerate() {
                    if self.listener(structure, m) == SHARED {
                        for (o, v) in o.iter_mut().zip(&shared) {
                            *o += v;
                        }
                    }
                }
            } else {
                bank.render(&views, floor, &mut out[listener]);
            }
        }
        self.robot(joints, rng, self.floor(1), &mut out);
        Ok(out)
    }

    /// Who hears plate `structure` as microphone `m` does: `m` itself where it is glued to
    /// it, else [`SHARED`] (every microphone elsewhere hears the same, through coupling).
    fn listener(&self, structure: usize, m: usize) -> usize {
        if self.mics[m].structure == structure {
            m
        } else {
            SHARED
        }
    }

    /// The level below which a bank of `modes` modes is silent, per mode, m/s: all of them
    /// together below SILENCE_DBFS.
    fn floor(&self, modes: usize) -> f32 {
        let full_scale = self.params.sensor.full_scale_velocity_m_s;
        (full_scale * 10f64.powf(SILENCE_DBFS / 20.0) / modes.max(1) as f64) as f32
    }

    /// The path from plate point `uv` of structure `s` to `mic` for a wave of `frequency`:
    /// delay (s), direct-wave mobility (m/s per N) and modal gains (1/kg) of the modes the
    /// microphone hears (all of them, heard through another structure).
    fn plate_path(
        &self,
        s: &Structure,
        index: usize,
        uv: [f64; 2],
        strike_shapes: &[f64],
        frequency: f64,
        mic: &Microphone,
    ) -> (f64, f64, Vec<f32>) {
        let Shape::Plate {
            kappa,
            size,
            areal_mass,
            loss_factor,
            ..
        } = &s.shape
        else {
            return (0.0, 0.0, Vec::new());
        };
        match (&mic.plate_point, mic.structure == index) {
            (Some((mic_uv, rest)), true) => {
                let f = frequency.clamp(50.0, 0.45 * self.sample_rate);
                let r = ((uv[0] - mic_uv[0]).powi(2) + (uv[1] - mic_uv[1]).powi(2)).sqrt() + rest;
                let group = bending_group_speed(*kappa, f);
                let delay = r / group;
                // Drive-point mobility 1 / (8 sqrt(D rho h)) = 1 / (8 kappa rho h); far field
                // spreads as sqrt(2 / (pi k r)), k = w / c_phase; loss exp(-pi f eta t).
                let k = 2.0 * PI * f / (group / 2.0);
                let spreading = (2.0 / (PI * k * r.max(NEAR_FIELD))).sqrt().min(1.0);
                let loss = (-PI * f * loss_factor * delay).exp();
                let direct = spreading * loss / (8.0 * kappa * areal_mass);
                let gains = mic
                    .audible
                    .iter()
                    .map(|&i| (strike_shapes[i] * mic.shapes[i]) as f32)
                    .collect();
                (delay, direct, gains)
            }
            _ => {
                // Heard through another structure: no geometry, the mode's mean shape.
                let mean = 1.0 / (areal_mass * size[0] * size[1]).sqrt();
                let gains = strike_shapes
                    .iter()
                    .map(|a| (s.coupling * a * mean) as f32)
                    .collect();
                (0.0, 0.0, gains)
            }
        }
    }

    /// Friction noise of the sliding contacts on friction structures.
    fn friction(
        &self,
        events: &ContactEvents,
        samples: usize,

        out: &mut [Vec<f32>],
        plate_drives: &mut PlateDrives,
    ) {
        let Some(params) = &self.params.task.friction else {
            return;
        };
        let fs = self.sample_rate;
        let dt = events.timestep;
        for contact in &events.sustained {
            let pair = [contact.body1 as usize, contact.body2 as usize];
            let Some((index, profile)) = pair.iter().find_map(|&b| {
                self.body_structures[b]
                    .iter()
                    .find_map(|s| self.profiles.get(s).map(|p| (*s, p)))
            }) else {
                continue;
            };
            if contact.track.iter().all(|e| e.2 < params.min_slip_m_s) {
                continue;
            }
            let s = &self.structures[index];
            let pose = &self.body_pose[s.body];
            // The board's roughness is the board's, not the episode's: a drag that starts at
            // the same place reads the same stretch of the profile, so that repeats of a drag
            // sound alike. The start (u, v) picks the stretch, rows of the profile
            // PROFILE_ROW_M apart per metre of v (a random start made each repeat's friction
            // noise a fresh draw).
            let mut x = contact
                .track
                .first()
                .and_then(|e| s.plate_point(to_body_frame(pose, e.3), 0.0))
                .map_or(0.0, |([u, v], _)| u + PROFILE_ROW_M * v);
            let chunk_steps = ((FRICTION_CHUNK / dt).round() as usize).max(1);
            for chunk in contact.track.chunks(chunk_steps) {
                let first = ((chunk[0].0 * fs).round() as usize).min(samples);
                let mut impulses = Vec::new();
                let (mut weight, mut place, mut slip_sum) = (0.0, [0.0; 3], 0.0);
                for (i, &(t, force, slip, position)) in chunk.iter().enumerate() {
                    let end = (((t + dt) * fs).round() as usize).min(samples);
                    let begin = ((t * fs).round() as usize).clamp(first, end);
                    let next = chunk.get(i + 1).filter(|n| (n.0 - t - dt).abs() < 1e-9);
                    let span = (end - begin).max(1) as f64;
                    while first + impulses.len() < begin {
                        impulses.push(0.0);
                    }
                    for k in 0..end - begin {
                        let a = k as f64 / span;
                        let (n_force, n_slip) = next.map_or((force, slip), |n| {
                            (force + a * (n.1 - force), slip + a * (n.2 - slip))
                        });
                        x += n_slip / fs;
                        let f = if n_slip >= params.min_slip_m_s {
                            n_force as f32 * profile.slope(x)
                        } else {
                            0.0
                        };
                        impulses.push(f / fs as f32);
                    }
                    if slip >= params.min_slip_m_s {
                        weight += force;
                        slip_sum += force * slip;
                        for k in 0..3 {
                            place[k] += force * position[k];
                        }
                    }
                }
                if weight <= 0.0 || impulses.is_empty() {
                    continue;
                }
                let place = place.map(|p| p / weight);
                let slip = slip_sum / weight;
                let Some((uv, _)) = s.plate_point(to_body_frame(pose, place), 0.0) else {
                    continue;
                };
                let strike_shapes = s.plate_shapes(uv);
                let frequency = slip / params.correlation_length_m;
                let mut shared_pushed = false;
                for (m, mic) in self.mics.iter().enumerate() {
                    let (delay, direct, gains) =
                        self.plate_path(s, index, uv, &strike_shapes, frequency, mic);
                    let start = first + (delay * fs).round() as usize;
                    if start >= samples {
                        continue;
                    }
                    if direct > 0.0 {
                        let g = (direct * fs) as f32;
                        for (o, j) in out[m][start..].iter_mut().zip(&impulses) {
                            *o += g * j;
                        }
                    }
                    let key = (index, self.listener(index, m));
                    if key.1 == SHARED && std::mem::replace(&mut shared_pushed, true) {
                        continue;
                    }
                    plate_drives
                        .entry(key)
                        .or_default()
                        .push((start, impulses.clone(), gains));
                }
            }
        }
    }

    /// The arm's gears at the tool-mounted microphones.
    fn robot(&self, joints: &JointLog, rng: &mut ChaCha8Rng, floor: f32, out: &mut [Vec<f32>]) {
        let Some(p) = &self.params.task.robot else {
            return;
        };
        let tool_mics: Vec<usize> = (0..self.mics.len())
            .filter(|&m| self.mics[m].on_tool)
            .collect();
        if tool_mics.is_empty() || joints.samples.is_empty() {
            return;
        }
        let fs = self.sample_rate;
        let samples = out[tool_mics[0]].len();
        let mut sound = vec![0.0f32; samples];
        let speed_at = |t: f64, j: usize| -> f64 {
            let log = &joints.samples;
            let i = log.partition_point(|s| s.t <= t);
            match (i.checked_sub(1).map(|k| &log[k]), log.get(i)) {
                (Some(a), Some(b)) => {
                    let w = (t - a.t) / (b.t - a.t);
                    (a.qd[j] + w * (b.qd[j] - a.qd[j])).abs()
                }
                (Some(a), None) => a.qd[j].abs(),
                (None, Some(b)) => b.qd[j].abs(),
                (None, None) => 0.0,
            }
        };
        let mut noise = sensor::SensorNoise::new(rng);
        // One phasor per joint and harmonic, carried across blocks.
        let mut phasors = vec![[(1.0f64, 0.0f64); 8]; 6];
        let mut block = 0;
        while block < samples {
            let end = (block + ROBOT_BLOCK).min(samples);
            let t = (block + end) as f64 / 2.0 / fs;
            let mut broadband2 = 0.0;
            for (j, (joint_phasors, &w)) in
                phasors.iter_mut().zip(&p.joint_transmission).enumerate()
            {
                let speed = speed_at(t, j);
                if speed <= 1e-4 || w <= 0.0 {
                    continue;
                }
                broadband2 += (p.broadband_velocity_at_1_rad_s_m_s * w * speed).powi(2);
                let level = p.velocity_at_1_rad_s_m_s * w * speed.powf(p.level_exponent);
                for (h, &relative) in p.mesh_harmonics.iter().enumerate().take(8) {
                    let f = p.mesh_hz_per_rad_s * speed * (h + 1) as f64;
                    let amplitude = (level * relative) as f32;
                    if f >= 0.45 * fs || amplitude.abs() < floor {
                        continue;
                    }
                    let (c, s) = ((2.0 * PI * f / fs).cos(), (2.0 * PI * f / fs).sin());
                    let (mut re, mut im) = joint_phasors[h];
                    for o in &mut sound[block..end] {
                        (re, im) = (re * c - im * s, re * s + im * c);
                        *o += amplitude * im as f32;
                    }
                    let norm = (re * re + im * im).sqrt();
                    joint_phasors[h] = (re / norm, im / norm);
                }
            }
            let sigma = broadband2.sqrt() as f32;
            if sigma >= floor {
                for o in &mut sound[block..end] {
                    *o += sigma * noise.sample();
                }
            }
            block = end;
        }
        for m in tool_mics {
            for (o, s) in out[m].iter_mut().zip(&sound) {
                *o += s;
            }
        }
    }

    /// Renders one episode: contact events and joint log in, the microphones' 16-bit audio
    /// out (`samples` long), reproducibly from `seed`.
    pub fn render(
        &self,
        events: &ContactEvents,
        joints: &JointLog,
        samples: usize,
        seed: u64,
    ) -> Result<Rendering, SoundError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let velocity = self.mic_velocity(events, joints, samples, &mut rng)?;
        let mut channels = velocity.clone();
        let mut chains = self
            .mics
            .iter()
            .map(|m| Ok(self.sensor_chain()?.with_gain_db(m.gain_db)))
            .collect::<Result<Vec<_>, SoundError>>()?;
        sensor::apply_channels(&mut chains, &mut channels);
        let clipped = sensor::digitize_channels(&mut channels, &self.params.sensor, &mut rng);
        for (n, mic) in clipped.iter().zip(&self.mics) {
            if *n > 0 {
                tracing::warn!(
                    "{}: {n} samples clipped; full_scale_velocity_m_s {} is too sensitive for this episode",
                    mic.site,
                    self.params.sensor.full_scale_velocity_m_s
                );
            }
        }
        Ok(Rendering {
            velocity,
            audio: Audio {
                sample_rate: self.sample_rate.round() as u32,
                channel_names: self.channel_names(),
                channels,
            },
            clipped,
        })
    }

    /// The sensor's linear part, fresh (zero state).
    pub fn sensor_chain(&self) -> Result<sensor::SensorChain, SoundError> {
        sensor::SensorChain::new(&self.params.sensor, self.sample_rate).map_err(sound_error)
    }
}

/// Refuses events holding a NaN or an infinity, naming the event and the field: they would
/// otherwise turn the whole recording into NaN.
fn check_finite(events: &ContactEvents) -> Result<(), SoundError> {
    for (i, impact) in events.impacts.iter().enumerate() {
        let fields = [
            ("onset", impact.onset),
            ("impulse", impact.impulse),
            ("approach_speed", impact.approach_speed),
        ];
        let local = impact.local1.iter().chain(&impact.local2);
        if let Some((name, value)) = fields
            .into_iter()
            .chain(local.map(|&v| ("local position", v)))
            .find(|(_, v)| !v.is_finite())
        {
            return Err(sound_error(format!("impact {i}: {name} is {value}")));
        }
        // Infinite where nothing can move; never NaN, zero or negative.
        if impact.effective_mass.is_nan() || impact.effective_mass <= 0.0 {
            return Err(sound_error(format!(
                "impact {i}: effective_mass is {}",
                impact.effective_mass
            )));
        }
    }
    for (i, contact) in events.sustained.iter().enumerate() {
        if let Some((t, ..)) = contact.track.iter().find(|(t, f, s, p)| {
            !(t.is_finite() && f.is_finite() && s.is_finite() && p.iter().all(|v| v.is_finite()))
        }) {
            return Err(sound_error(format!(
                "sustained contact {i}: a non-finite entry in its track at t = {t}"
            )));
        }
    }
    Ok(())
}

/// FNV-1a of a text: the fixed seed of what is part of the scene (a surface's grain, a jingle's
/// tuning stay the same from episode to episode, drawn from their names), and the hash that
/// datasets record of parameters and scene files.
pub fn fnv1a64(name: &str) -> u64 {
    // FNV-1a: stable across Rust versions and platforms, unlike std's hasher.
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests;
