//! A gap's files: `gap.json` (everything, for a program), `clips.csv` (one row per clip of
//! either side) and `pairs.csv` (one row per compared pair), for a spreadsheet or pandas.
//! Each is written whole or not at all.

use super::stats::{clip_columns, pair_columns};
use super::{Gap, GapError};
use crate::dataset::write_atomic;
use std::fmt::Write;
use std::path::Path;

pub const GAP_JSON: &str = "gap.json";
pub const CLIPS_CSV: &str = "clips.csv";
pub const PAIRS_CSV: &str = "pairs.csv";

/// Writes the three files into `dir` (created if missing).
pub fn write(gap: &Gap, dir: &Path) -> Result<(), GapError> {
    std::fs::create_dir_all(dir).map_err(|error| crate::dataset::DatasetError::Io {
        path: dir.to_path_buf(),
        error,
    })?;
    let json = serde_json::to_vec_pretty(gap).expect("a gap serialises");
    write_atomic(&dir.join(GAP_JSON), &json)?;
    write_atomic(&dir.join(CLIPS_CSV), clips_csv(gap).as_bytes())?;
    write_atomic(&dir.join(PAIRS_CSV), pairs_csv(gap).as_bytes())?;
    Ok(())
}

fn cell(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v}"))
}

/// `side,episode,action_id,repeat,` then every clip column.
pub fn clips_csv(gap: &Gap) -> String {
    let mut text = String::new();
    let Some(first) = gap.clips_a.first().or(gap.clips_b.first()) else {
        return text;
    };
    let names: Vec<String> = clip_columns(first).into_iter().map(|c| c.0).collect();
    writeln!(text, "side,episode,action_id,repeat,{}", names.join(",")).unwrap();
    for (side, clips) in [("a", &gap.clips_a), ("b", &gap.clips_b)] {
        for clip in clips {
            let values: Vec<String> = clip_columns(clip).into_iter().map(|c| cell(c.1)).collect();
            writeln!(
                text,
                "{side},{},{},{},{}",
                clip.episode,
                clip.action_id,
                clip.repeat,
                values.join(",")
            )
            .unwrap();
        }
    }
    text
}

/// `episode_a,episode_b,action_a,action_b,` then every pair column.
pub fn pairs_csv(gap: &Gap) -> String {
    let mut text = String::new();
    let Some(first) = gap.pairs.first() else {
        return text;
    };
    let names: Vec<String> = pair_columns(first).into_iter().map(|c| c.0).collect();
    writeln!(
        text,
        "episode_a,episode_b,action_a,action_b,{}",
        names.join(",")
    )
    .unwrap();
    for pair in &gap.pairs {
        let values: Vec<String> = pair_columns(pair).into_iter().map(|c| cell(c.1)).collect();
        writeln!(
            text,
            "{},{},{},{},{}",
            pair.episode_a,
            pair.episode_b,
            pair.action_a,
            pair.action_b,
            values.join(",")
        )
        .unwrap();
    }
    text
}
