//! A sound-parameter override (`--sound FILE`): a TOML file that changes some of a task's sound
//! parameters and leaves the rest as the task's files say, so that a calibration's result, a
//! robot that sounds different or a what-if is one small file instead of an edited copy of
//! the assets.
//!
//! It has the layout of the files it overrides: `[sensor]` and `[materials.NAME]` as in
//! `sensor.toml` and `materials.toml`, and the task file's `[[structure]]`, `[[striker]]`,
//! `[[microphone]]`, `[chatter]`, `[friction]` and `[robot]`. A table changes only the keys it
//! gives; an entry of `[[structure]]` names the structure it changes (`name`), one of
//! `[[microphone]]` its `site`, one of `[[striker]]` its `bodies`; any other value replaces the
//! whole. The result is checked as the task's files are (every field known, every name
//! matched), so a typo is an error that names it, never a parameter silently left alone.
//! `strikes` cannot be overridden: they say which impacts are the task's, not how they sound.

use crate::SoundError;
use crate::params::SoundParams;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The keys an entry of an array of tables is matched by, per array.
const KEYS: [(&str, &str); 3] = [
    ("structure", "name"),
    ("microphone", "site"),
    ("striker", "bodies"),
];

/// A parsed override and the file it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct SoundOverride {
    pub path: PathBuf,
    document: Value,
}

impl SoundOverride {
    /// Reads and parses `path` (its values are checked when it is applied to a task's
    /// parameters, which say what each may be).
    pub fn read(path: &Path) -> Result<Self, SoundError> {
        let text = std::fs::read_to_string(path).map_err(|error| SoundError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(path, &text)
    }

    /// Parses an override's text, read from `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Self, SoundError> {
        let table: toml::Table = toml::from_str(text).map_err(|error| SoundError::Format {
            path: path.to_path_buf(),
            error,
        })?;
        let document = serde_json::to_value(table).expect("TOML is JSON");
        if document.get("strikes").is_some() {
            return Err(invalid(
                path,
                "strikes: the task's strike bodies say which impacts are its strikes, not how they sound; they cannot be overridden",
            ));
        }
        Ok(SoundOverride {
            path: path.to_path_buf(),
            document,
        })
    }

    /// An override from a JSON value of the same layout (a calibration's result), attributed
    /// to `path`.
    pub fn from_value(path: &Path, document: Value) -> Result<Self, SoundError> {
        let text = toml::to_string(&document)
            .map_err(|e| invalid(path, format!("not a table of parameters: {e}")))?;
        Self::parse(path, &text)
    }

    /// Its content, in the layout of the files.
    pub fn document(&self) -> &Value {
        &self.document
    }

    /// `params` with this override applied, checked.
    pub fn apply(&self, params: &SoundParams) -> Result<SoundParams, SoundError> {
        let mut whole = serde_json::to_value(params).expect("parameters serialise");
        let Value::Object(doc) = &self.document else {
            return Err(invalid(&self.path, "not a table"));
        };
        for (key, patch) in doc {
            // The shared files' tables are the parameters' own; the rest are the task file's.
            let (target, path) = match key.as_str() {
                "sensor" | "materials" => (&mut whole[key.as_str()], key.clone()),
                _ => (&mut whole["task"][key.as_str()], key.clone()),
            };
            if target.is_null() && !matches!(key.as_str(), "chatter" | "friction" | "robot") {
                return Err(invalid(
                    &self.path,
                    format!("{key}: the sound files have no such table"),
                ));
            }
            merge(target, patch, &path).map_err(|reason| invalid(&self.path, reason))?;
        }
        serde_json::from_value(whole)
            .map_err(|e| invalid(&self.path, format!("the parameters it makes: {e}")))
    }
}

fn invalid(path: &Path, reason: impl std::fmt::Display) -> SoundError {
    SoundError::Invalid(format!("sound override {}: {reason}", path.display()))
}

/// Merges `patch` into `target` at `path` (for messages): tables key by key, arrays of tables
/// entry by entry by their key ([`KEYS`]), anything else replaced.
fn merge(target: &mut Value, patch: &Value, path: &str) -> Result<(), String> {
    match (target, patch) {
        (Value::Object(t), Value::Object(p)) => {
            for (key, value) in p {
                let inner = format!("{path}.{key}");
                match t.get_mut(key) {
                    Some(existing) => merge(existing, value, &inner)?,
                    None => {
                        t.insert(key.clone(), value.clone());
                    }
                }
            }
            Ok(())
        }
        (Value::Array(t), Value::Array(p)) if p.iter().all(Value::is_object) => {
            let field = path.rsplit('.').next().unwrap_or(path);
            let Some((_, key)) = KEYS.iter().find(|(array, _)| *array == field) else {
                *t = p.clone();
                return Ok(());
            };
            for entry in p {
                let wanted = entry.get(*key).ok_or_else(|| {
                    format!("{path}: an entry without its {key}, which says which one it changes")
                })?;
                let existing = t
                    .iter_mut()
                    .find(|e| e.get(*key) == Some(wanted))
                    .ok_or_else(|| format!("{path}: no entry with {key} = {wanted}"))?;
                merge(existing, entry, &format!("{path}[{wanted}]"))?;
            }
            Ok(())
        }
        (target, patch) => {
            if !target.is_null() && kind(target) != kind(patch) {
                return Err(format!("{path}: {} expected, not {patch}", kind(target)));
            }
            *target = patch.clone();
            Ok(())
        }
    }
}

/// A value's kind, as a message names it.
fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "nothing",
        Value::Bool(_) => "true or false",
        Value::Number(_) => "a number",
        Value::String(_) => "text",
        Value::Array(_) => "a list",
        Value::Object(_) => "a table",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::{Assets, TaskId};

    fn defaults() -> SoundParams {
        SoundParams::load(&Assets::Embedded, TaskId::Rattling).unwrap()
    }

    fn apply(text: &str) -> Result<SoundParams, SoundError> {
        SoundOverride::parse(Path::new("o.toml"), text)?.apply(&defaults())
    }

    #[test]
    fn an_empty_override_changes_nothing() {
        assert_eq!(apply("").unwrap(), defaults());
    }

    #[test]
    fn an_override_changes_what_it_names_and_nothing_else() {
        let changed = apply(
            "[sensor]\nnoise_floor_dbfs = -60.0\n\n[materials.abs]\nloss_factor = 0.05\n\n\
             [[structure]]\nname = \"shell\"\nthickness_m = 0.003\n\n[chatter]\nspread_s = 0.01\n",
        )
        .unwrap();
        let mut expected = defaults();
        expected.sensor.noise_floor_dbfs = -60.0;
        expected.materials.get_mut("abs").unwrap().loss_factor = 0.05;
        match &mut expected.task.structures[0].kind {
            crate::params::StructureKind::Plate { thickness_m, .. } => *thickness_m = 0.003,
            other => panic!("the rattle's shell is a plate: {other:?}"),
        }
        expected.task.chatter.as_mut().unwrap().spread_s = 0.01;
        assert_eq!(changed, expected);
    }

    #[test]
    fn every_mistake_is_refused_by_name() {
        let cases = [
            (
                "[[structure]]\nname = \"shell\"\nthicknes_m = 0.003\n",
                "thicknes_m",
            ),
            (
                "[[structure]]\nname = \"plate\"\nthickness_m = 0.003\n",
                "no entry with name = \"plate\"",
            ),
            ("[[structure]]\nthickness_m = 0.003\n", "without its name"),
            ("[sensor]\nnoise_floor = -60.0\n", "noise_floor"),
            (
                "[sensor]\nnoise_floor_dbfs = \"loud\"\n",
                "noise_floor_dbfs",
            ),
            ("[materials.steel]\nloss_factor = 0.01\n", "missing field"),
            (
                "[room]\nsize = 3\n",
                "room: the sound files have no such table",
            ),
            ("strikes = [\"rattle_shell\"]\n", "strikes"),
            ("[sensor\n", "o.toml"),
        ];
        for (text, needle) in cases {
            let e = apply(text)
                .err()
                .unwrap_or_else(|| panic!("{text:?} was taken"));
            let message = e.to_string();
            assert!(message.contains(needle), "{text:?}: {message}");
            assert!(message.contains("o.toml"), "{text:?}: {message}");
        }
    }

    #[test]
    fn a_calibrations_values_round_trip_through_a_file() {
        let value = serde_json::json!({"sensor": {"noise_floor_dbfs": -70.0}});
        let o = SoundOverride::from_value(Path::new("fit.toml"), value).unwrap();
        assert_eq!(o.apply(&defaults()).unwrap().sensor.noise_floor_dbfs, -70.0);
    }
}
