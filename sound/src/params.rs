//! The sound model's parameters, as they are written in `assets/ur10_urdf/sound/`: physical
//! quantities with their units in the field names. Parsing rejects unknown fields, so a typo
//! in a parameter file is an error naming the field, never a silently ignored value.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    pub youngs_modulus_pa: f64,
    pub poisson: f64,
    pub density_kg_m3: f64,
    pub loss_factor: f64,
}

impl Material {
    /// The plane-strain modulus E / (1 - nu^2) that Hertz contact combines, Pa.
    pub fn plane_modulus(&self) -> f64 {
        self.youngs_modulus_pa / (1.0 - self.poisson * self.poisson)
    }
}

/// The contact microphone and the converter behind it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    pub capacitance_f: f64,
    pub load_ohm: f64,
    pub resonance_hz: f64,
    pub resonance_q: f64,
    pub resonance_gain_db: f64,
    pub full_scale_velocity_m_s: f64,
    pub noise_floor_dbfs: f64,
    pub bits: u32,
}

impl Sensor {
    /// Corner of the piezo's RC high-pass, Hz.
    pub fn highpass_hz(&self) -> f64 {
        1.0 / (std::f64::consts::TAU * self.load_ohm * self.capacitance_f)
    }
}

/// A task file's `[sensor]`: any subset of the shared sensor's fields.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorOverride {
    pub capacitance_f: Option<f64>,
    pub load_ohm: Option<f64>,
    pub resonance_hz: Option<f64>,
    pub resonance_q: Option<f64>,
    pub resonance_gain_db: Option<f64>,
    pub full_scale_velocity_m_s: Option<f64>,
    pub noise_floor_dbfs: Option<f64>,
    pub bits: Option<u32>,
}

impl SensorOverride {
    pub fn apply(&self, base: &Sensor) -> Sensor {
        Sensor {
            capacitance_f: self.capacitance_f.unwrap_or(base.capacitance_f),
            load_ohm: self.load_ohm.unwrap_or(base.load_ohm),
            resonance_hz: self.resonance_hz.unwrap_or(base.resonance_hz),
            resonance_q: self.resonance_q.unwrap_or(base.resonance_q),
            resonance_gain_db: self.resonance_gain_db.unwrap_or(base.resonance_gain_db),
            full_scale_velocity_m_s: self
                .full_scale_velocity_m_s
                .unwrap_or(base.full_scale_velocity_m_s),
            noise_floor_dbfs: self.noise_floor_dbfs.unwrap_or(base.noise_floor_dbfs),
            bits: self.bits.unwrap_or(base.bits),
        }
    }
}

/// How a structure's modes are found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum StructureKind {
    /// A simply supported rectangular plate: analytic mode frequencies and shapes, so that the
    /// strike's and the microphone's positions set each mode's gain, and bending-wave
    /// propagation from the strike to each microphone.
    Plate {
        /// Side lengths along `axes`, m.
        size_m: [f64; 2],
        thickness_m: f64,
        /// The structure body's frame axes ("x", "y" or "z") along the two sides; the plate is
        /// centred on the body's origin.
        axes: [String; 2],
        /// Highest mode kept, Hz.
        max_frequency_hz: f64,
        /// What the plate loses to what holds it (the table it lies on, the walls it is glued
        /// to), added to its material's internal loss factor: a built-in plate's total loss is
        /// the sum of its internal, radiation and boundary losses, and a board lying on a table
        /// loses far more to the table than to its own wood.
        #[serde(default)]
        mounting_loss_factor: f64,
    },
    /// Modes given by their measured frequencies (no geometry): small parts whose shape the
    /// microphone does not resolve.
    Modes {
        frequencies_hz: Vec<f64>,
        loss_factors: Vec<f64>,
        /// Relative excitation of each mode.
        weights: Vec<f64>,
        /// The mass whose velocity an impulse sets, kg (velocity = weight x impulse / mass).
        modal_mass_kg: f64,
        /// Fixed detuning of each part matched by `bodies`, as a fraction, up to +-detune.
        #[serde(default)]
        detune: f64,
        /// Random detuning of each hit, as a fraction, up to +-hit_detune.
        #[serde(default)]
        hit_detune: f64,
    },
}

/// (Unknown fields are refused by [`StructureKind`], which receives every field `Structure`
/// does not take: serde's `flatten` rules out `deny_unknown_fields` here.)
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Structure {
    pub name: String,
    /// MuJoCo bodies whose impacts excite it: exact names, or prefixes ending in `*`.
    pub bodies: Vec<String>,
    pub material: String,
    #[serde(flatten)]
    pub kind: StructureKind,
    /// Radius of curvature where it is struck, m; absent for a flat surface.
    pub contact_radius_m: Option<f64>,
    /// Fraction of its velocity that reaches a microphone mounted on another structure.
    #[serde(default)]
    pub coupling: f64,
}

/// A body that strikes structures without ringing itself (a bead, the ball, the rope).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Striker {
    pub bodies: Vec<String>,
    pub material: String,
    pub radius_m: f64,
}

/// Collisions too many or too small to simulate, drawn around each simulated impact of
/// `bodies` (unsimulated beads, a jingle pair's chatter).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chatter {
    pub bodies: Vec<String>,
    /// Mean of the Poisson count of extra collisions per simulated impact.
    pub extra_events_per_impact: f64,
    /// They follow the impact within this time, s.
    pub spread_s: f64,
    /// Range of their impulse as a fraction of the impact's.
    pub impulse_fraction: [f64; 2],
    /// They land within this distance of the impact's place along each axis, m: the parts
    /// they stand for travel with the simulated one (a bead cluster). Absent: anywhere on the
    /// struck structure.
    #[serde(default)]
    pub place_spread_m: Option<f64>,
}

/// Friction noise of sustained sliding contacts on `structures`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    pub structures: Vec<String>,
    /// Rms slope of the surface profile read out by the sliding contact.
    pub roughness_slope: f64,
    /// Correlation length of the profile, m.
    pub correlation_length_m: f64,
    /// Slower slip is silent, m/s.
    pub min_slip_m_s: f64,
}

/// The arm's own sound at tool-mounted microphones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSound {
    /// Gear-mesh frequency per joint speed, Hz per rad/s.
    pub mesh_hz_per_rad_s: f64,
    /// Relative amplitudes of the mesh frequency's harmonics (first = the fundamental).
    pub mesh_harmonics: Vec<f64>,
    /// Mesh-tone velocity amplitude at the microphone for one joint at 1 rad/s, m/s.
    pub velocity_at_1_rad_s_m_s: f64,
    /// Level grows as speed^level_exponent.
    pub level_exponent: f64,
    /// Rms of the broadband part for one joint at 1 rad/s, m/s.
    pub broadband_velocity_at_1_rad_s_m_s: f64,
    /// Fraction of each joint's sound that reaches the tool (base ... wrist 3).
    pub joint_transmission: [f64; 6],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Microphone {
    /// The MuJoCo site where it is mounted.
    pub site: String,
    /// The structure it is glued to.
    pub structure: String,
    /// Its sensitivity against the sensor file's, dB (0: as the file says): two contact
    /// microphones glued by hand differ by a few dB.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub gain_db: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// One task's sound file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSound {
    pub strikes: StrikeBodies,
    #[serde(default)]
    pub sensor: SensorOverride,
    #[serde(rename = "structure")]
    pub structures: Vec<Structure>,
    #[serde(default, rename = "striker")]
    pub strikers: Vec<Striker>,
    pub chatter: Option<Chatter>,
    pub friction: Option<Friction>,
    pub robot: Option<RobotSound>,
    #[serde(rename = "microphone")]
    pub microphones: Vec<Microphone>,
}

/// The bodies whose impacts are a task's strikes (exact names, or prefixes ending in `*`): what
/// the episode's contact summary counts (`ContactEvents::summary`). The task's sound file holds
/// the one list of them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct StrikeBodies(pub Vec<String>);

impl StrikeBodies {
    /// Whether impacts on body `name` are strikes.
    pub fn contains(&self, name: &str) -> bool {
        self.0.iter().any(|p| matches(p, name))
    }

    /// The first pattern that names none of `bodies`: a misspelt pattern would count no
    /// strike at all, silently.
    pub fn unmatched(&self, bodies: &[&str]) -> Option<&str> {
        self.0
            .iter()
            .find(|p| !bodies.iter().any(|b| matches(p, b)))
            .map(String::as_str)
    }
}

/// Everything the sound model of one task needs, resolved: the task's file with the shared
/// sensor and materials. (Read back only through an override, `overrides`, which checks every
/// field.)
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoundParams {
    pub sensor: Sensor,
    pub materials: BTreeMap<String, Material>,
    pub task: TaskSound,
}

impl SoundParams {
    /// The task's microphones' sites, in channel order.
    pub fn microphone_sites(&self) -> Vec<&str> {
        self.task
            .microphones
            .iter()
            .map(|m| m.site.as_str())
            .collect()
    }
}

/// Whether `name` matches a body pattern (an exact name, or a prefix ending in `*`).
pub use aurl_gym::variation::matches;
