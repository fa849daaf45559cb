//! A protocol's time on a device, projected from rates that were measured (`rates.toml`, each
//! with the command, machine and date that gave it), never from guesses: a stage whose
//! settings no rate was measured at is said to be unmeasured, not estimated.

use super::{Protocol, Work};
use anyhow::{Result, bail};
use serde::Deserialize;

/// The measured rates, as committed beside this file.
const RATES: &str = include_str!("rates.toml");

/// One measured rate.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rate {
    /// The workload's kind it times (`pretrain` stands for every variant's).
    pub stage: String,
    /// `host` for the simulation's stages (the CPU, whatever trains), else a `--device`.
    pub device: String,
    /// The settings a training rate was measured at.
    pub width: Option<f64>,
    pub preset: Option<String>,
    /// Episodes (simulation) or training clips a second.
    pub per_s: f64,
    pub measured: String,
    pub machine: String,
    pub date: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Rates {
    rate: Vec<Rate>,
}

/// The committed rates, each checked: a positive, finite rate.
pub fn measured() -> Result<Vec<Rate>> {
    let rates: Rates = toml::from_str(RATES)?;
    for r in &rates.rate {
        if !(r.per_s.is_finite() && r.per_s > 0.0) {
            bail!("rates.toml: {} on {}: per_s {}", r.stage, r.device, r.per_s);
        }
    }
    Ok(rates.rate)
}

/// One stage kind's projected time on a device, and the rate it came from.
pub struct Projection<'a> {
    pub seconds: f64,
    pub rate: &'a Rate,
}

/// The work `w` counts for its stage kind: episodes for the simulation's, clips for training's.
fn amount(w: &Work) -> usize {
    if w.training_clips > 0 {
        w.training_clips
    } else {
        w.episodes
    }
}

/// Whether `rate` times stage kind `kind` of `protocol` on `device`.
fn applies(rate: &Rate, kind: &str, protocol: &Protocol, device: &str) -> bool {
    // Every pretraining (each variant, each method) takes the pretraining rate, measured on
    // BYOL's: SimSiam runs no target network, so it is an upper bound of its time (the demo
    // measured SimSiam's pretraining at 70 % of BYOL's).
    let stage = if kind.starts_with("pretrain ") {
        "pretrain"
    } else {
        kind
    };
    rate.stage == stage
        && (rate.device == "host" || rate.device == device)
        && rate.width.is_none_or(|w| w == protocol.width)
        && rate.preset.as_ref().is_none_or(|p| *p == protocol.preset)
}

/// `w`'s time on `device` by the first rate measured at its settings, if any was.
pub fn project<'a>(
    rates: &'a [Rate],
    w: &Work,
    protocol: &Protocol,
    device: &str,
) -> Option<Projection<'a>> {
    if amount(w) == 0 {
        return None;
    }
    rates
        .iter()
        .find(|r| applies(r, &w.kind, protocol, device))
        .map(|rate| Projection {
            seconds: amount(w) as f64 / rate.per_s,
            rate,
        })
}

/// Seconds as a person reads a long duration.
pub fn duration(seconds: f64) -> String {
    match seconds {
        s if s < 120.0 => format!("{s:.0} s"),
        s if s < 7_200.0 => format!("{:.0} min", s / 60.0),
        s if s < 172_800.0 => format!("{:.1} h", s / 3_600.0),
        s => format!("{:.0} h ({:.0} days)", s / 3_600.0, s / 86_400.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Scale;

    #[test]
    fn every_committed_rate_parses_with_its_source_and_date() {
        let rates = measured().unwrap();
        assert!(rates.len() >= 5);
        for r in &rates {
            assert!(!r.measured.is_empty() && !r.machine.is_empty(), "{r:?}");
            assert_eq!(r.date.len(), "2026-12-14".len(), "{r:?}");
        }
    }

    /// The paper's BYOL on the CPU is its clips over the measured rate; a device and a
    /// scale no rate was measured on project nothing.
    #[test]
    fn the_papers_pretraining_projects_from_its_measured_rate_and_nothing_else_is_guessed() {
        let rates = measured().unwrap();
        let paper = Protocol::of(Scale::Paper).checked().unwrap();
        let work = paper.workload();
        let aurl = work.iter().find(|w| w.kind == "pretrain aurl").unwrap();
        let p = project(&rates, aurl, &paper, "cpu").unwrap();
        assert_eq!(p.seconds, aurl.training_clips as f64 / 24.8);
        assert!(project(&rates, aurl, &paper, "wgpu").is_none());
        let collect = work.iter().find(|w| w.kind == "collect and split").unwrap();
        assert!(project(&rates, collect, &paper, "wgpu").is_some());
        let demo = Protocol::of(Scale::Demo).checked().unwrap();
        let demo_work = demo.workload();
        let demo_aurl = demo_work
            .iter()
            .find(|w| w.kind == "pretrain aurl")
            .unwrap();
        assert!(project(&rates, demo_aurl, &demo, "cpu").is_none());
        let oracle = work.iter().find(|w| w.kind == "evaluate Oracle").unwrap();
        assert!(project(&rates, oracle, &paper, "cpu").is_none());
    }

    #[test]
    fn durations_read_as_a_person_says_them() {
        for (s, text) in [
            (5.0, "5 s"),
            (600.0, "10 min"),
            (9_000.0, "2.5 h"),
            (9_360_000.0, "2600 h (108 days)"),
        ] {
            assert_eq!(duration(s), text);
        }
    }
}
