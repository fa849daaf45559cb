//! Why an episode stopped early, in one vocabulary for every backend: the simulator's
//! controller model, the real controller's safety modes and the client's own watchdog all end
//! in a [`Fault`], which the dataset keeps in the episode's row. A protective stop and an
//! emergency stop must never look alike: one is the arm meeting its surroundings, the other a
//! person stopping it.

use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fault {
    /// The arm pushed on its surroundings harder than the safety force limit, for longer than
    /// an impact lasts: the controller braked and stopped the program.
    ProtectiveStop { force_n: f64, limit_n: f64 },
    /// A commanded motion would have taken a joint out of its position range: the controller
    /// stopped the program before it did.
    JointLimit {
        joint: usize,
        target_rad: f64,
        limit_rad: f64,
    },
    /// An emergency stop (a button, or the safety system's own): only a person may clear it.
    EmergencyStop { detail: String },
    /// The real controller's safety system holds the arm, in the mode it names
    /// (`PROTECTIVE_STOP`, `SAFEGUARD_STOP`, `VIOLATION`, ...): what its dashboard or RTDE said.
    SafetyStop { mode: String },
    /// The connection to the controller was lost during the episode.
    Disconnect { detail: String },
    /// The client stopped feeding the controller's watchdog, which stopped the arm.
    Watchdog { detail: String },
    /// A stop the controller reported in its own words that none of the above describes, or
    /// one recorded by an earlier version of aurl as text.
    Controller { detail: String },
}

impl Fault {
    /// A protective stop, whatever its cause: the arm met something, or a joint its range.
    pub fn is_protective_stop(&self) -> bool {
        match self {
            Fault::ProtectiveStop { .. } | Fault::JointLimit { .. } => true,
            Fault::SafetyStop { mode } => mode == "PROTECTIVE_STOP",
            // As earlier versions wrote one, in words.
            Fault::Controller { detail } => detail.starts_with("protective stop"),
            _ => false,
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::ProtectiveStop { force_n, limit_n } => write!(
                f,
                "protective stop: the tool pushed on the work cell with {force_n:.0} N (limit {limit_n:.0} N)"
            ),
            Fault::JointLimit {
                joint,
                target_rad,
                limit_rad,
            } => write!(
                f,
                "protective stop: joint {joint} target {target_rad:.3} rad is outside its position limit of +-{limit_rad:.3} rad"
            ),
            Fault::EmergencyStop { detail } => write!(f, "emergency stop: {detail}"),
            Fault::SafetyStop { mode } => write!(f, "the safety system holds the arm: {mode}"),
            Fault::Disconnect { detail } => write!(f, "disconnected from the controller: {detail}"),
            Fault::Watchdog { detail } => {
                write!(f, "the controller's watchdog stopped the arm: {detail}")
            }
            Fault::Controller { detail } => f.write_str(detail),
        }
    }
}

/// Reads an optional fault as this version writes it, or as the plain text that datasets of
/// earlier versions hold (kept as [`Fault::Controller`], word for word).
pub fn deserialize_optional_fault<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<Fault>, D::Error> {
    use serde::de::Error;
    match Option::<serde_json::Value>::deserialize(deserializer)? {
        None => Ok(None),
        Some(serde_json::Value::String(detail)) => Ok(Some(Fault::Controller { detail })),
        Some(value) => Fault::deserialize(value)
            .map(Some)
            .map_err(|e| D::Error::custom(format!("fault: {e}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Row {
        #[serde(default, deserialize_with = "deserialize_optional_fault")]
        fault: Option<Fault>,
    }

    fn read(json: &str) -> Result<Option<Fault>, serde_json::Error> {
        serde_json::from_str::<Row>(json).map(|r| r.fault)
    }

    #[test]
    fn every_fault_reads_back_as_written() {
        let all = [
            Fault::ProtectiveStop {
                force_n: 312.0,
                limit_n: 150.0,
            },
            Fault::JointLimit {
                joint: 0,
                target_rad: 6.29,
                limit_rad: std::f64::consts::TAU,
            },
            Fault::EmergencyStop {
                detail: "the teach pendant's button".into(),
            },
            Fault::SafetyStop {
                mode: "SAFEGUARD_STOP".into(),
            },
            Fault::Disconnect {
                detail: "RTDE: connection reset".into(),
            },
            Fault::Watchdog {
                detail: "no input for 0.5 s".into(),
            },
            Fault::Controller {
                detail: "C204A3: joint 2 overcurrent".into(),
            },
        ];
        for fault in all {
            let json = format!("{{\"fault\": {}}}", serde_json::to_string(&fault).unwrap());
            assert_eq!(read(&json).unwrap(), Some(fault));
        }
        assert_eq!(read("{\"fault\": null}").unwrap(), None);
        assert_eq!(read("{}").unwrap(), None);
    }

    #[test]
    fn an_earlier_version_s_text_is_kept_word_for_word() {
        let text = "protective stop: the tool pushed on the work cell with 312 N (limit 150 N)";
        let fault = read(&format!("{{\"fault\": \"{text}\"}}"))
            .unwrap()
            .unwrap();
        assert_eq!(fault.to_string(), text);
        assert!(fault.is_protective_stop());
    }

    #[test]
    fn a_protective_stop_and_an_emergency_stop_never_look_alike() {
        let p = Fault::ProtectiveStop {
            force_n: 200.0,
            limit_n: 150.0,
        };
        let e = Fault::EmergencyStop {
            detail: "pressed".into(),
        };
        assert!(p.is_protective_stop() && !e.is_protective_stop());
        assert_ne!(
            serde_json::to_value(&p).unwrap()["kind"],
            serde_json::to_value(&e).unwrap()["kind"]
        );
    }

    #[test]
    fn an_unknown_kind_or_field_is_refused() {
        assert!(read("{\"fault\": {\"kind\": \"meteor\"}}").is_err());
        assert!(read("{\"fault\": 3}").is_err());
    }
}
