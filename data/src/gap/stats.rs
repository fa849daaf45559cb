//! The distributions a gap reports: each figure's median and spread over the clips of a side or
//! over the pairs, under one name each (the names the CSV columns and the report use).

use super::{ClipFigures, PairFigures};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A figure over many clips or pairs: its count, mean, and its 10th, 50th and 90th percentiles
/// (nearest rank), NaNs left out.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    pub n: usize,
    pub mean: f64,
    pub p10: f64,
    pub median: f64,
    pub p90: f64,
}

impl Distribution {
    /// `None` for no finite values.
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if sorted.is_empty() {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        let at = |p: f64| sorted[((sorted.len() - 1) as f64 * p).round() as usize];
        Some(Distribution {
            n: sorted.len(),
            mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
            p10: at(0.1),
            median: at(0.5),
            p90: at(0.9),
        })
    }
}

/// The median of `values` (sorted in place); `None` for none.
pub fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    (!values.is_empty()).then(|| values[(values.len() - 1) / 2])
}

pub fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// A clip's figures by name, each microphone's under its index (`rms_dbfs.0`): the CSV's
/// columns. Modes are not among them (a clip has a list of them).
pub fn clip_columns(clip: &ClipFigures) -> Vec<(String, Option<f64>)> {
    let mut columns = Vec::new();
    for (m, r) in clip.rms_dbfs.iter().enumerate() {
        columns.push((format!("rms_dbfs.{m}"), Some(*r)));
    }
    for (m, d) in clip.level_difference_db.iter().enumerate() {
        columns.push((format!("level_difference_db.{}", m + 1), Some(*d)));
    }
    columns.push(("centroid_hz".into(), clip.centroid_hz));
    columns.push(("first_strike_s".into(), clip.first_strike_s));
    columns.push(("strikes".into(), Some(clip.strikes as f64)));
    columns.push((
        "modes".into(),
        Some(clip.modes.iter().map(Vec::len).sum::<usize>() as f64),
    ));
    columns
}

/// A pair's figures by name: the CSV's columns.
pub fn pair_columns(pair: &PairFigures) -> Vec<(String, Option<f64>)> {
    let mut columns = vec![
        ("action_distance".to_string(), Some(pair.action_distance)),
        ("log_mel_l1_db".into(), Some(pair.log_mel_l1_db)),
        ("multiscale_spectral".into(), Some(pair.multiscale_spectral)),
        ("envelope_dtw".into(), Some(pair.envelope_dtw)),
        ("envelope_dtw_on_a".into(), pair.envelope_dtw_on_a),
        ("envelope_dtw_on_b".into(), pair.envelope_dtw_on_b),
        (
            "first_strike_difference_s".into(),
            pair.first_strike_difference_s,
        ),
        (
            "strike_difference".into(),
            Some(pair.strike_difference as f64),
        ),
    ];
    for (m, d) in pair.rms_difference_db.iter().enumerate() {
        columns.push((format!("rms_difference_db.{m}"), Some(*d)));
    }
    columns.extend([
        (
            "centroid_difference_cents".into(),
            pair.centroid_difference_cents,
        ),
        ("modes_matched".into(), Some(pair.modes_matched as f64)),
        ("modes_a".into(), Some(pair.modes_a as f64)),
        ("mode_error_cents".into(), pair.mode_error_cents),
        ("mode_decay_ratio".into(), pair.mode_decay_ratio),
    ]);
    columns
}

/// Every column's values over `rows`, by name.
fn values<T>(
    rows: &[T],
    columns: impl Fn(&T) -> Vec<(String, Option<f64>)>,
) -> BTreeMap<String, Vec<f64>> {
    let mut values: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for row in rows {
        for (name, value) in columns(row) {
            values.entry(name).or_default().extend(value);
        }
    }
    values
}

/// The clip figures' values by name, and every fitted mode's frequency and decay (what the
/// distributions and the page's histograms are of).
pub fn clip_values(clips: &[ClipFigures]) -> BTreeMap<String, Vec<f64>> {
    let mut all = values(clips, clip_columns);
    let modes = || clips.iter().flat_map(|c| c.modes.iter().flatten());
    let frequencies: Vec<f64> = modes().map(|m| m.frequency_hz).collect();
    let decays: Vec<f64> = modes().filter_map(|m| m.decay_per_s).collect();
    for (name, v) in [
        ("mode_frequency_hz", frequencies),
        ("mode_decay_per_s", decays),
    ] {
        if !v.is_empty() {
            all.insert(name.into(), v);
        }
    }
    all
}

/// The pair figures' values by name.
pub fn pair_values(pairs: &[PairFigures]) -> BTreeMap<String, Vec<f64>> {
    values(pairs, pair_columns)
}

/// Each named set of values' distribution (sets without a finite value left out).
pub fn distributions(values: &BTreeMap<String, Vec<f64>>) -> BTreeMap<String, Distribution> {
    values
        .iter()
        .filter_map(|(name, v)| Distribution::of(v).map(|d| (name.clone(), d)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank_without_nans() {
        let d = Distribution::of(&[5.0, f64::NAN, 1.0, 3.0, 2.0, 4.0]).unwrap();
        assert_eq!(
            (d.n, d.p10, d.median, d.p90, d.mean),
            (5, 1.0, 3.0, 5.0, 3.0)
        );
        assert_eq!(Distribution::of(&[f64::NAN]), None);
        assert_eq!(median(&mut [4.0, 1.0]), Some(1.0));
        assert_eq!(median(&mut []), None);
    }
}
