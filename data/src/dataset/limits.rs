//! The bounds on everything a dataset directory can declare. A file is data, not a budget: a
//! count read from it is checked against these before anything is planned or allocated from
//! it, so that an edited `dataset.json` (`repeats = 2^63`) is an error naming the field at once
//! instead of an overflow, an allocation of terabytes or hours of work.
//!
//! Each bound is far beyond what the paper's protocol needs (5 tasks x 1 000 actions x 5
//! repeats of 4 s at 44.1 kHz on 2 or 3 microphones) and far below what would exhaust a
//! machine.

/// Unique actions of one collection (the paper: 1 000).
pub const MAX_ACTIONS: usize = 1_000_000;
/// Repeats of one action (the paper: 5).
pub const MAX_REPEATS: usize = 10_000;
/// Episodes of one collection: 10 million 4-s clips are some 3.5 TB of audio.
pub const MAX_EPISODES: usize = 10_000_000;
/// Microphones (channels of a WAV).
pub const MAX_CHANNELS: usize = 64;
/// Dimensions of an action (the paper's largest: 7).
pub const MAX_ACTION_DIMS: usize = 64;
/// Sample rates a contact microphone is recorded at, Hz.
pub const MIN_SAMPLE_RATE: u32 = 1_000;
pub const MAX_SAMPLE_RATE: u32 = 384_000;
/// Samples per channel of a clip: 380 s at 44.1 kHz (the paper's clips are 4 s).
pub const MAX_CLIP_SAMPLES: usize = 1 << 24;
/// `dataset.json`: its backend settings hold the sound model's parameters (some 30 KB).
pub const MAX_METADATA_BYTES: u64 = 16 << 20;
/// One manifest row (some 600 bytes).
pub const MAX_ROW_BYTES: u64 = 64 << 10;
/// `split.json` per episode of the dataset (an id of at most 8 digits and a comma, twice).
pub const MAX_SPLIT_BYTES_PER_EPISODE: u64 = 32;

/// Parallel workers of one command (threads, each with its own backend or buffers).
pub const MAX_JOBS: usize = 1024;

/// The largest manifest of `episodes` rows (and a trailing line's worth).
pub fn max_manifest_bytes(episodes: usize) -> u64 {
    (episodes as u64 + 1) * MAX_ROW_BYTES
}

/// A collection's counts: `actions` and `repeats` (named by `names`, so that the collector's
/// options and the metadata's fields are each called what the user wrote), their product, and
/// a shard count of at most one shard per action.
pub fn check_plan(
    actions: usize,
    repeats: usize,
    shard_count: usize,
    names: [&str; 2],
) -> Result<(), String> {
    let [a, r] = names;
    within(a, actions, 1, MAX_ACTIONS)?;
    within(r, repeats, 1, MAX_REPEATS)?;
    within(
        &format!("{a} x {r}"),
        actions.saturating_mul(repeats),
        1,
        MAX_EPISODES,
    )?;
    if shard_count > actions {
        return Err(format!(
            "{shard_count} shards of {actions} actions: at most one shard per action"
        ));
    }
    Ok(())
}

/// `value` within `[min, max]`, or an error naming `field`.
pub fn within(field: &str, value: usize, min: usize, max: usize) -> Result<(), String> {
    if value < min || value > max {
        return Err(format!("{field} = {value}: must be within {min}..={max}"));
    }
    Ok(())
}
