//! The sound parameters a calibration can fit, by name, each with the range it is searched
//! over and the override ([`SoundOverride`]) that sets it:
//!
//! | name | sets | range |
//! |---|---|---|
//! | `gain` | the converter's full scale (`sensor.full_scale_velocity_m_s`; larger is quieter) | a quarter to 4 times the task's, on a log scale |
//! | `noise-floor` | `sensor.noise_floor_dbfs` | 30 dB either side of the task's, at most -20 dBFS |
//! | `resonance` | the piezo's resonance, `sensor.resonance_hz` | half to twice the task's, log |
//! | `loss:MATERIAL` | a sounding structure's material's internal `loss_factor` | a quarter to 4 times, log |
//! | `mounting-loss:STRUCTURE` | a plate's `mounting_loss_factor` | 0 to 4 times the task's (at least to 0.05) |
//! | `mic-gain:SITE` | one microphone's sensitivity against the sensor's, `gain_db` of its `[[microphone]]` (dB) | 12 dB either side |
//! | `frequency-scale` | every mode's frequency, by this factor: plates' thickness (a thin plate's modes rise with it, and its mass per area with them), measured modes' frequencies | 0.8 to 1.25, log |

use crate::SoundError;
use crate::overrides::SoundOverride;
use crate::params::{SoundParams, StructureKind};
use aurl_gym::variation::{Draw, PHYSICS_PARAMETERS, Target, VaryError};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::path::Path;

/// One fittable parameter of a task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Knob {
    pub name: String,
    /// The task's value (1 for a scale).
    pub default: f64,
    pub low: f64,
    pub high: f64,
    /// Searched on a log scale (a ratio matters, not a difference).
    pub log: bool,
}

impl Knob {
    fn ratio(name: String, default: f64, factor: f64) -> Self {
        Knob {
            name,
            default,
            low: default / factor,
            high: default * factor,
            log: true,
        }
    }

    /// The value at `u` in [0, 1] across its range.
    pub fn at(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            self.low * (self.high / self.low).powf(u)
        } else {
            self.low + u * (self.high - self.low)
        }
    }

    /// Where `value` lies across its range, in [0, 1].
    pub fn position(&self, value: f64) -> f64 {
        let u = if self.log {
            (value / self.low).ln() / (self.high / self.low).ln()
        } else {
            (value - self.low) / (self.high - self.low)
        };
        u.clamp(0.0, 1.0)
    }
}

/// The names `knob` takes for `params`' task, with their ranges: every one the table lists.
pub fn available(params: &SoundParams) -> Vec<Knob> {
    let s = &params.sensor;
    let mut knobs = vec![
        Knob::ratio("gain".into(), s.full_scale_velocity_m_s, 4.0),
        Knob {
            name: "noise-floor".into(),
            default: s.noise_floor_dbfs,
            low: s.noise_floor_dbfs - 30.0,
            high: (s.noise_floor_dbfs + 30.0).min(-20.0),
            log: false,
        },
        Knob::ratio("resonance".into(), s.resonance_hz, 2.0),
    ];
    let mut materials: Vec<&str> = params
        .task
        .structures
        .iter()
        .map(|st| st.material.as_str())
        .collect();
    materials.sort_unstable();
    materials.dedup();
    for m in materials {
        if let Some(material) = params.materials.get(m) {
            knobs.push(Knob::ratio(format!("loss:{m}"), material.loss_factor, 4.0));
        }
    }
    for st in &params.task.structures {
        if let StructureKind::Plate {
            mounting_loss_factor,
            ..
        } = st.kind
        {
            knobs.push(Knob {
                name: format!("mounting-loss:{}", st.name),
                default: mounting_loss_factor,
                low: 0.0,
                high: (4.0 * mounting_loss_factor).max(0.05),
                log: false,
            });
        }
    }
    for m in &params.task.microphones {
        knobs.push(Knob {
            name: format!("mic-gain:{}", m.site),
            default: m.gain_db,
            low: m.gain_db - 12.0,
            high: m.gain_db + 12.0,
            log: false,
        });
    }
    knobs.push(Knob::ratio("frequency-scale".into(), 1.0, 1.25));
    knobs
}

/// The knobs named in `names` (each once), or the default set: the gain, every loss factor
/// and the frequency scale.
pub fn chosen(params: &SoundParams, names: Option<&[String]>) -> Result<Vec<Knob>, SoundError> {
    let all = available(params);
    let Some(names) = names else {
        return Ok(all
            .into_iter()
            .filter(|k| {
                k.name == "gain" || k.name.starts_with("loss:") || k.name == "frequency-scale"
            })
            .collect());
    };
    let mut picked: Vec<Knob> = Vec::new();
    for name in names {
        let knob = all.iter().find(|k| &k.name == name).ok_or_else(|| {
            let known: Vec<&str> = all.iter().map(|k| k.name.as_str()).collect();
            SoundError::Invalid(format!(
                "no sound parameter {name:?} for this task; it has {}",
                known.join(", ")
            ))
        })?;
        if picked.iter().any(|k| &k.name == name) {
            return Err(SoundError::Invalid(format!("{name:?} is named twice")));
        }
        picked.push(knob.clone());
    }
    if picked.is_empty() {
        return Err(SoundError::Invalid("no parameters to fit".into()));
    }
    Ok(picked)
}

/// The override that sets each of `knobs` to its value in `values` on `params`' task,
/// attributed to `path`.
pub fn override_for(
    params: &SoundParams,
    knobs: &[Knob],
    values: &[f64],
    path: &Path,
) -> Result<SoundOverride, SoundError> {
    let mut doc = json!({});
    let mut structures: Vec<Value> = Vec::new();
    let mut microphones: Vec<Value> = Vec::new();
    let mut structure = |name: &str, key: &str, value: Value| match structures
        .iter_mut()
        .find(|e| e["name"] == name)
    {
        Some(entry) => entry[key] = value,
        None => structures.push(json!({ "name": name, key: value })),
    };
    for (knob, &value) in knobs.iter().zip(values) {
        match knob.name.as_str() {
            "gain" => doc["sensor"]["full_scale_velocity_m_s"] = json!(value),
            "noise-floor" => doc["sensor"]["noise_floor_dbfs"] = json!(value),
            "resonance" => doc["sensor"]["resonance_hz"] = json!(value),
            "frequency-scale" => {
                for st in &params.task.structures {
                    match &st.kind {
                        StructureKind::Plate { thickness_m, .. } => {
                            structure(&st.name, "thickness_m", json!(thickness_m * value));
                        }
                        StructureKind::Modes { frequencies_hz, .. } => {
                            let scaled: Vec<f64> =
                                frequencies_hz.iter().map(|f| f * value).collect();
                            structure(&st.name, "frequencies_hz", json!(scaled));
                        }
                    }
                }
            }
            name => {
                if let Some(m) = name.strip_prefix("loss:") {
                    doc["materials"][m]["loss_factor"] = json!(value);
                } else if let Some(st) = name.strip_prefix("mounting-loss:") {
                    structure(st, "mounting_loss_factor", json!(value));
                } else if let Some(site) = name.strip_prefix("mic-gain:") {
                    microphones.push(json!({ "site": site, "gain_db": value }));
                } else {
                    return Err(SoundError::Invalid(format!("no parameter {name:?}")));
                }
            }
        }
    }
    if !structures.is_empty() {
        doc["structure"] = Value::Array(structures);
    }
    if !microphones.is_empty() {
        doc["microphone"] = Value::Array(microphones);
    }
    SoundOverride::from_value(path, doc)
}

/// `params` with the sound parameters among `draws` (one episode's draws of a domain
/// randomisation) applied to their values in `params`; `None` where none of them is a sound
/// parameter. A name this task does not have is refused, listing those it has and the
/// physical ones.
pub fn varied(params: &SoundParams, draws: &[Draw]) -> Result<Option<SoundParams>, VaryError> {
    let sound: Vec<&Draw> = draws
        .iter()
        .filter(|d| matches!(d.target, Target::Sound(_)))
        .collect();
    if sound.is_empty() {
        return Ok(None);
    }
    let refused = |e: SoundError| VaryError::Parameter {
        parameter: sound
            .iter()
            .map(|d| d.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        why: format!(
            "{e} (and the physical parameters {})",
            PHYSICS_PARAMETERS.join(", ")
        ),
    };
    let names: Vec<String> = sound.iter().map(|d| d.name.clone()).collect();
    let knobs = chosen(params, Some(&names)).map_err(refused)?;
    let values: Vec<f64> = knobs
        .iter()
        .zip(&sound)
        .map(|(knob, d)| d.spread.apply(knob.default, d.value))
        .collect();
    override_for(params, &knobs, &values, Path::new("--randomize"))
        .and_then(|o| o.apply(params))
        .map(Some)
        .map_err(refused)
}

/// The sound model of one episode's draws where they need one of their own (sound parameters
/// drawn, or a microphone moved: `scene` describes the varied scene), else `None`.
pub fn varied_model(
    params: &SoundParams,
    draws: &[Draw],
    scene: impl FnOnce() -> crate::SoundScene,
    sample_rate: f64,
) -> Result<Option<crate::SoundModel>, VaryError> {
    let drawn = varied(params, draws)?;
    if drawn.is_none() && !draws.iter().any(Draw::moves_microphone) {
        return Ok(None);
    }
    let params = drawn.unwrap_or_else(|| params.clone());
    crate::SoundModel::new(&scene(), params, sample_rate)
        .map(Some)
        .map_err(|e| VaryError::Backend(Box::new(e)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::{Assets, TaskId};

    fn params() -> SoundParams {
        SoundParams::load(&Assets::Embedded, TaskId::StrikingVertical).unwrap()
    }

    #[test]
    fn a_knobs_range_maps_both_ways_and_the_default_set_is_the_tables() {
        let knobs = chosen(&params(), None).unwrap();
        let names: Vec<&str> = knobs.iter().map(|k| k.name.as_str()).collect();
        assert_eq!(names, ["gain", "loss:plywood", "frequency-scale"]);
        for k in &knobs {
            assert!(
                (k.at(k.position(k.default)) / k.default - 1.0).abs() < 1e-12,
                "{k:?}"
            );
            assert!(
                (k.at(0.0) - k.low).abs() < 1e-12 && (k.at(1.0) - k.high).abs() < 1e-9 * k.high
            );
        }
        let e = chosen(&params(), Some(&["loss:steel".into()]))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("loss:plywood") && e.contains("loss:steel"),
            "{e}"
        );
    }

    #[test]
    fn an_override_sets_each_knob_where_it_acts() {
        let p = params();
        let knobs = chosen(
            &p,
            Some(&[
                "gain".into(),
                "loss:plywood".into(),
                "frequency-scale".into(),
                "mounting-loss:board".into(),
                "mic-gain:mic_board_top".into(),
            ]),
        )
        .unwrap();
        let o = override_for(
            &p,
            &knobs,
            &[0.5, 0.02, 1.1, 0.03, -3.0],
            Path::new("fit.toml"),
        )
        .unwrap();
        let q = o.apply(&p).unwrap();
        let gains: Vec<(&str, f64)> = q
            .task
            .microphones
            .iter()
            .map(|m| (m.site.as_str(), m.gain_db))
            .collect();
        assert_eq!(gains, [("mic_board_top", -3.0), ("mic_board_side", 0.0)]);
        assert_eq!(q.sensor.full_scale_velocity_m_s, 0.5);
        assert_eq!(q.materials["plywood"].loss_factor, 0.02);
        let board = q
            .task
            .structures
            .iter()
            .find(|s| s.name == "board")
            .unwrap();
        let original = p
            .task
            .structures
            .iter()
            .find(|s| s.name == "board")
            .unwrap();
        match (&board.kind, &original.kind) {
            (
                StructureKind::Plate {
                    thickness_m: t,
                    mounting_loss_factor: m,
                    ..
                },
                StructureKind::Plate {
                    thickness_m: t0, ..
                },
            ) => {
                assert!((t / t0 - 1.1).abs() < 1e-12);
                assert_eq!(*m, 0.03);
            }
            other => panic!("the board is a plate: {other:?}"),
        }
        // Nothing else moved.
        assert_eq!(q.sensor.noise_floor_dbfs, p.sensor.noise_floor_dbfs);
    }
}
