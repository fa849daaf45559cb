//! Domain randomisation as data: which parameters of a simulated episode are drawn afresh for
//! each episode, from which distributions (`aurl collect --randomize FILE`), and the draws
//! themselves, which a dataset records per episode.
//!
//! The draws are a function of the episode's seed alone (their own ChaCha stream of it,
//! [`VARIATION_STREAM`], so that they never disturb the numbers the episode itself draws), so
//! that an episode is replayed by its seed and the file, and `aurl dataset verify` checks each
//! row's draws by drawing them again. What a parameter's name means is stated here
//! ([`Quantity`]); each engine applies it to what it builds from ([`crate::RobotBackend::vary`])
//! with [`Draw`]'s matching and checks, so that every engine refuses the same mistakes in the
//! same words, before any episode runs.
//!
//! The file is TOML, one table of parameters:
//!
//! ```toml
//! [randomize]
//! "mass:rattle_bead*" = { scale = [0.8, 1.25] }   # a factor, drawn log-uniformly
//! "mic-y:mic_rattle" = { offset = [-0.003, 0.003] } # added, drawn uniformly (m)
//! ```
//!
//! A `scale` multiplies the default by a factor drawn log-uniformly between its bounds (a ratio
//! matters, not a difference, and 0.8 and 1.25 are then equally likely); an `offset` adds a
//! value drawn uniformly between its bounds. Equal bounds fix the value.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The ChaCha stream of an episode's seed that its draws come from (the backends' own numbers
/// come from stream 0): "vary" in ASCII.
pub const VARIATION_STREAM: u64 = 0x7661_7279;

/// The most parameters one variation draws (a bound for readers of recorded ones).
pub const MAX_PARAMETERS: usize = 256;

/// How one parameter's draw changes its default.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Spread {
    /// The default times a factor drawn log-uniformly in `[low, high]` (both positive).
    Scale([f64; 2]),
    /// The default plus a value drawn uniformly in `[low, high]`, in the parameter's units.
    Offset([f64; 2]),
}

impl Spread {
    fn bounds(&self) -> [f64; 2] {
        match *self {
            Spread::Scale(b) | Spread::Offset(b) => b,
        }
    }

    /// The draw at `u` in [0, 1).
    fn at(&self, u: f64) -> f64 {
        match *self {
            Spread::Scale([low, high]) => low * (high / low).powf(u),
            Spread::Offset([low, high]) => low + u * (high - low),
        }
    }

    /// The parameter's value for `draw` from its default.
    pub fn apply(&self, default: f64, draw: f64) -> f64 {
        match self {
            Spread::Scale(_) => default * draw,
            Spread::Offset(_) => default + draw,
        }
    }

    fn check(&self) -> Result<(), String> {
        let [low, high] = self.bounds();
        if !(low.is_finite() && high.is_finite()) || low > high {
            return Err(format!(
                "bounds [{low}, {high}]: two finite numbers, the lower first"
            ));
        }
        if matches!(self, Spread::Scale(_)) && low <= 0.0 {
            return Err(format!(
                "scale [{low}, {high}]: a factor is positive (use offset to add)"
            ));
        }
        Ok(())
    }
}

/// A physical quantity of the scene a draw changes (its kind, and which bodies, geoms, joints
/// or sites it acts on, by name pattern: an exact name, or a prefix ending in `*`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// `mass:BODIES`: the bodies' masses, their inertias with them (kg).
    Mass(String),
    /// `friction:BODIES`: the sliding friction of the bodies' geoms.
    Friction(String),
    /// `contact-timeconst:BODIES`: the time constant of the bodies' contacts (s): their
    /// softness, how far they give before they push back.
    ContactTimeconst(String),
    /// `contact-dampratio:BODIES`: the damping ratio of the bodies' contacts: below 1 a contact
    /// rebounds, which is the engine's restitution.
    ContactDampratio(String),
    /// `joint-stiffness:JOINTS`: the joints' spring stiffness (N m/rad, N/m).
    JointStiffness(String),
    /// `joint-damping:JOINTS`: the joints' damping (N m s/rad, N s/m).
    JointDamping(String),
    /// `mic-x:SITE`, `mic-y:SITE`, `mic-z:SITE`: a microphone site's position along its body's
    /// axis (m); offsets only.
    MicrophonePosition { site: String, axis: usize },
}

/// What a parameter's name names: a physical quantity, or a sound parameter (one of those
/// `aurl calibrate --list` lists: `gain`, `noise-floor`, `loss:MATERIAL`, ...), which the
/// sound model's own names check.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Target {
    Physics(Quantity),
    Sound(String),
}

/// The physical parameters' prefixes, for messages.
pub const PHYSICS_PARAMETERS: [&str; 9] = [
    "mass:BODIES",
    "friction:BODIES",
    "contact-timeconst:BODIES",
    "contact-dampratio:BODIES",
    "joint-stiffness:JOINTS",
    "joint-damping:JOINTS",
    "mic-x:SITE",
    "mic-y:SITE",
    "mic-z:SITE",
];

impl Target {
    /// The target of a parameter's name; a name with no physical prefix is a sound
    /// parameter's.
    pub fn parse(name: &str) -> Result<Target, String> {
        let Some((kind, what)) = name.split_once(':') else {
            return Ok(Target::Sound(name.to_string()));
        };
        let empty = what.is_empty();
        let what = what.to_string();
        let physics = match kind {
            "mass" => Quantity::Mass(what),
            "friction" => Quantity::Friction(what),
            "contact-timeconst" => Quantity::ContactTimeconst(what),
            "contact-dampratio" => Quantity::ContactDampratio(what),
            "joint-stiffness" => Quantity::JointStiffness(what),
            "joint-damping" => Quantity::JointDamping(what),
            "mic-x" | "mic-y" | "mic-z" => Quantity::MicrophonePosition {
                site: what,
                axis: usize::from(kind.as_bytes()[4] - b'x'),
            },
            _ => return Ok(Target::Sound(name.to_string())),
        };
        if empty {
            return Err(format!(
                "{name:?} names no bodies, joints or site after ':'"
            ));
        }
        Ok(Target::Physics(physics))
    }
}

/// Whether `name` matches `pattern`: an exact name, or a prefix ending in `*`.
pub fn matches(pattern: &str, name: &str) -> bool {
    match pattern.strip_suffix('*') {
        Some(prefix) => name.starts_with(prefix),
        None => pattern == name,
    }
}

/// One episode's draws: each parameter's factor or offset, by name.
pub type Draws = BTreeMap<String, f64>;

/// One draw, ready to apply: its target, its spread and the drawn value.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    pub name: String,
    pub target: Target,
    pub spread: Spread,
    pub value: f64,
}

#[derive(Debug, Error)]
pub enum VariationError {
    #[error("reading {path}: {error}")]
    Read {
        path: PathBuf,
        #[source]
        error: std::io::Error,
    },
    #[error("{path}: {error}")]
    Format {
        path: PathBuf,
        #[source]
        error: toml::de::Error,
    },
    #[error("{path}: {parameter}: {why}")]
    Invalid {
        path: PathBuf,
        parameter: String,
        why: String,
    },
}

/// The parameters drawn per episode, and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variation {
    pub randomize: BTreeMap<String, Spread>,
}

impl Variation {
    /// Reads and checks `path`.
    pub fn read(path: &Path) -> Result<Self, VariationError> {
        let text = std::fs::read_to_string(path).map_err(|error| VariationError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(path, &text)
    }

    /// Parses and checks a file's text, read from `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Self, VariationError> {
        let variation: Variation =
            toml::from_str(text).map_err(|error| VariationError::Format {
                path: path.to_path_buf(),
                error,
            })?;
        variation
            .check()
            .map_err(|(parameter, why)| VariationError::Invalid {
                path: path.to_path_buf(),
                parameter,
                why,
            })?;
        Ok(variation)
    }

    /// Every parameter's name parses and its spread is sound; the first one that is not, with
    /// why. A dataset's recorded variation is checked with it too.
    pub fn check(&self) -> Result<(), (String, String)> {
        if self.randomize.is_empty() {
            return Err(("randomize".into(), "no parameters to draw".into()));
        }
        if self.randomize.len() > MAX_PARAMETERS {
            return Err((
                "randomize".into(),
                format!(
                    "{} parameters, at most {MAX_PARAMETERS}",
                    self.randomize.len()
                ),
            ));
        }
        for (name, spread) in &self.randomize {
            let fail = |why: String| (name.clone(), why);
            spread.check().map_err(fail)?;
            if let Target::Physics(Quantity::MicrophonePosition { .. }) =
                Target::parse(name).map_err(fail)?
                && matches!(spread, Spread::Scale(_))
            {
                return Err(fail(
                    "a position is moved by an offset (m), not scaled".into(),
                ));
            }
        }
        Ok(())
    }

    /// The draws of the episode seeded with `seed`: one uniform number a parameter, in the
    /// parameters' name order, from the seed's [`VARIATION_STREAM`].
    pub fn draw(&self, seed: u64) -> Draws {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(VARIATION_STREAM);
        self.randomize
            .iter()
            .map(|(name, spread)| (name.clone(), spread.at(rng.random::<f64>())))
            .collect()
    }

    /// `draws` (this variation's) with their targets and spreads, for a backend to apply.
    pub fn resolve(&self, draws: &Draws) -> Result<Vec<Draw>, VaryError> {
        draws
            .iter()
            .map(|(name, &value)| {
                let refused = |why: String| VaryError::Parameter {
                    parameter: name.clone(),
                    why,
                };
                let spread = *self
                    .randomize
                    .get(name)
                    .ok_or_else(|| refused("is not one of the variation's parameters".into()))?;
                Ok(Draw {
                    name: name.clone(),
                    target: Target::parse(name).map_err(refused)?,
                    spread,
                    value,
                })
            })
            .collect()
    }
}

impl Draw {
    /// Whether it moves a microphone (the sound model then needs the scene again).
    pub fn moves_microphone(&self) -> bool {
        matches!(
            self.target,
            Target::Physics(Quantity::MicrophonePosition { .. })
        )
    }

    /// The refusal of this draw, for `why`.
    pub fn refused(&self, why: String) -> VaryError {
        VaryError::Parameter {
            parameter: self.name.clone(),
            why,
        }
    }

    /// The indices of `names` (an engine's bodies, joints or sites: its `what`s) that the
    /// draw's `pattern` matches, or a refusal that lists what the scene has.
    pub fn matching(
        &self,
        pattern: &str,
        names: &[String],
        what: &str,
    ) -> Result<Vec<usize>, VaryError> {
        let found: Vec<usize> = (0..names.len())
            .filter(|&i| !names[i].is_empty() && matches(pattern, &names[i]))
            .collect();
        if found.is_empty() {
            let mut known: Vec<&str> = names
                .iter()
                .map(String::as_str)
                .filter(|n| !n.is_empty())
                .collect();
            known.truncate(40);
            return Err(self.refused(format!(
                "{pattern:?} matches no {what} of the scene; it has {}",
                known.join(", ")
            )));
        }
        Ok(found)
    }

    /// The value this draw gives `default` (`of`, for the message), refused if it is not
    /// finite or falls below `floor` (or on it, where `strict`).
    pub fn applied_to(
        &self,
        default: f64,
        floor: f64,
        strict: bool,
        of: &str,
    ) -> Result<f64, VaryError> {
        let v = self.spread.apply(default, self.value);
        if !v.is_finite() || v < floor || (strict && v == floor) {
            return Err(self.refused(format!(
                "the draw {} takes {of} from {default} to {v}, out of its range",
                self.value
            )));
        }
        Ok(v)
    }

    /// Refused where this draw scales a zero (`what` of `owner`), which would change nothing.
    pub fn scalable(&self, v: f64, what: &str, owner: &str) -> Result<f64, VaryError> {
        if v == 0.0 && matches!(self.spread, Spread::Scale(_)) {
            return Err(self.refused(format!("{owner} has no {what} to scale")));
        }
        Ok(v)
    }

    /// Refused unless `site` is one of `microphones` (the task's).
    pub fn check_microphone(&self, site: &str, microphones: &[&str]) -> Result<(), VaryError> {
        if microphones.contains(&site) {
            Ok(())
        } else {
            Err(self.refused(format!(
                "{site:?} is not one of the task's microphones ({})",
                microphones.join(", ")
            )))
        }
    }
}

/// Why a backend could not vary its parameters as asked.
#[derive(Debug, Error)]
pub enum VaryError {
    /// The backend has no parameters to vary (a real robot), or not these.
    #[error("the {backend} backend cannot vary {what}")]
    Unsupported { backend: String, what: String },
    /// A parameter names nothing in the scene, or its value is out of its range.
    #[error("{parameter}: {why}")]
    Parameter { parameter: String, why: String },
    /// The backend failed applying them.
    #[error(transparent)]
    Backend(Box<dyn std::error::Error + Send + Sync>),
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Variation, VariationError> {
        Variation::parse(Path::new("vary.toml"), text)
    }

    #[test]
    fn draws_are_the_seeds_and_stay_within_their_bounds() {
        let v = parse(
            r#"[randomize]
            "mass:bead*" = { scale = [0.8, 1.25] }
            "mic-z:mic" = { offset = [-0.002, 0.002] }
            "gain" = { scale = [1.0, 1.0] }"#,
        )
        .unwrap();
        assert_eq!(v.draw(7), v.draw(7));
        assert_ne!(v.draw(7), v.draw(8));
        let mut below_one = 0;
        for seed in 0..2000 {
            let d = v.draw(seed);
            let (m, z, g) = (d["mass:bead*"], d["mic-z:mic"], d["gain"]);
            assert!(
                (0.8..=1.25).contains(&m) && (-0.002..=0.002).contains(&z),
                "{d:?}"
            );
            assert_eq!(g, 1.0);
            below_one += usize::from(m < 1.0);
        }
        // Log-uniform: 0.8 and 1.25 are equally far from 1, so half the factors fall below it.
        assert!(
            (900..1100).contains(&below_one),
            "{below_one} of 2000 below 1"
        );
    }

    #[test]
    fn the_draws_do_not_share_the_episode_s_own_numbers() {
        let v = parse("[randomize]\ngain = { offset = [0.0, 1.0] }").unwrap();
        let own: f64 = ChaCha8Rng::seed_from_u64(3).random();
        assert_ne!(v.draw(3)["gain"], own);
    }

    /// Names parse to their targets, row by row; anything else is a sound parameter's name.
    #[test]
    fn names_parse_to_their_targets() {
        use Quantity::*;
        let rows: [(&str, Target); 8] = [
            ("mass:rope*", Target::Physics(Mass("rope*".into()))),
            ("friction:ball", Target::Physics(Friction("ball".into()))),
            (
                "contact-timeconst:swat_board",
                Target::Physics(ContactTimeconst("swat_board".into())),
            ),
            (
                "contact-dampratio:ball",
                Target::Physics(ContactDampratio("ball".into())),
            ),
            (
                "joint-stiffness:swatter_bend*",
                Target::Physics(JointStiffness("swatter_bend*".into())),
            ),
            (
                "joint-damping:rope_j*",
                Target::Physics(JointDamping("rope_j*".into())),
            ),
            (
                "mic-y:mic_board_left",
                Target::Physics(MicrophonePosition {
                    site: "mic_board_left".into(),
                    axis: 1,
                }),
            ),
            ("loss:plywood", Target::Sound("loss:plywood".into())),
        ];
        for (name, target) in rows {
            assert_eq!(Target::parse(name).unwrap(), target, "{name}");
        }
        assert!(
            Target::parse("mass:")
                .unwrap_err()
                .contains("names no bodies")
        );
    }

    #[test]
    fn a_bad_file_is_refused_naming_the_parameter() {
        let refused = |text: &str, says: &str| {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains("vary.toml") && e.contains(says), "{e}");
        };
        refused(
            "[randomize]\n\"mass:a\" = { scale = [0.0, 2.0] }",
            "positive",
        );
        refused(
            "[randomize]\n\"mass:a\" = { scale = [2.0, 1.0] }",
            "lower first",
        );
        refused(
            "[randomize]\n\"mic-x:m\" = { scale = [0.9, 1.1] }",
            "offset",
        );
        refused(
            "[randomize]\n\"mass:a\" = { spread = [0.9, 1.1] }",
            "spread",
        );
        refused("[randomize]\n", "no parameters");
        refused("randomise = 1", "randomise");
    }

    #[test]
    fn a_spread_applies_as_it_says() {
        assert_eq!(Spread::Scale([0.5, 2.0]).apply(3.0, 2.0), 6.0);
        assert_eq!(Spread::Offset([-1.0, 1.0]).apply(3.0, -0.5), 2.5);
    }
}
