//! `split.json`: the split by unique action (all repeats of an action on one side), as the
//! paper's code splits (200 test actions of 1 000, seed 42).

use super::{
    DatasetError, DatasetLock, Layout, Metadata, episode_ids, invalid, limits, read_metadata,
    read_text, write_atomic,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::Path;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Split {
    pub seed: u64,
    pub test_actions: Vec<usize>,
    pub train_actions: Vec<usize>,
    pub test_episodes: Vec<usize>,
    pub train_episodes: Vec<usize>,
}

impl Split {
    /// What is wrong with this split for the dataset `metadata` describes: every action of the
    /// directory on exactly one side, none that it does not hold, and each side's episodes
    /// exactly those of its actions, in order.
    pub fn check(&self, metadata: &Metadata) -> Vec<String> {
        let mut problems = Vec::new();
        let held: BTreeSet<usize> = metadata.held_actions().collect();
        let (test, train): (BTreeSet<usize>, BTreeSet<usize>) = (
            self.test_actions.iter().copied().collect(),
            self.train_actions.iter().copied().collect(),
        );
        for (side, list, set) in [
            ("test_actions", &self.test_actions, &test),
            ("train_actions", &self.train_actions, &train),
        ] {
            if set.len() != list.len() {
                problems.push(format!("{side}: an action listed twice"));
            }
            if let Some(a) = set.difference(&held).next() {
                problems.push(format!("{side}: action {a} is not in this dataset"));
            }
        }
        if let Some(a) = test.intersection(&train).next() {
            problems.push(format!(
                "action {a} is in both test_actions and train_actions"
            ));
        }
        let sides: BTreeSet<usize> = test.union(&train).copied().collect();
        if let Some(a) = held.difference(&sides).next() {
            problems.push(format!(
                "action {a} is on neither side ({} of the {} actions are missing)",
                held.difference(&sides).count(),
                held.len()
            ));
        }
        let episodes = |actions: &BTreeSet<usize>| -> Vec<usize> {
            actions
                .iter()
                .filter(|a| held.contains(a))
                .flat_map(|&a| metadata.episodes_of(a))
                .collect()
        };
        for (side, list, actions) in [
            ("test_episodes", &self.test_episodes, &test),
            ("train_episodes", &self.train_episodes, &train),
        ] {
            if *list != episodes(actions) {
                problems.push(format!(
                    "{side}: not the repeats of its side's actions, in order"
                ));
            }
        }
        problems
    }
}

/// Reads `split.json`, bounded by the size a split of this dataset can have.
pub fn read_split(layout: &Layout) -> Result<Split, DatasetError> {
    let metadata = read_metadata(layout)?;
    let episodes = episode_ids(&metadata).count() as u64;
    let path = layout.split();
    let text = read_text(&path, 4096 + episodes * limits::MAX_SPLIT_BYTES_PER_EPISODE)?;
    serde_json::from_str(&text).map_err(|e| invalid(&path, format!("not a split: {e}")))
}

/// Splits the dataset's unique actions into `test_actions` for testing and the rest for
/// training, shuffled reproducibly from `seed` (as the authors' code: 200 of 1000, seed 42), and saves the
/// split beside the data as `split.json`, under the directory's lock.
pub fn split(dir: &Path, test_actions: usize, seed: u64) -> Result<Split, DatasetError> {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let layout = Layout::new(dir);
    let metadata = read_metadata(&layout)?;
    let _lock = DatasetLock::exclusive(dir, &format!("aurl dataset split (seed {seed})"))?;
    let mut actions: Vec<usize> = metadata.held_actions().collect();
    if test_actions == 0 || test_actions >= actions.len() {
        return Err(invalid(
            &layout.metadata(),
            format!(
                "{} unique actions cannot give {test_actions} test actions and some to train on",
                actions.len()
            ),
        ));
    }
    actions.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    let mut test = actions[..test_actions].to_vec();
    let mut train = actions[test_actions..].to_vec();
    test.sort_unstable();
    train.sort_unstable();
    let episodes = |ids: &[usize]| {
        ids.iter()
            .flat_map(|&a| metadata.episodes_of(a))
            .collect::<Vec<_>>()
    };
    let split = Split {
        seed,
        test_episodes: episodes(&test),
        train_episodes: episodes(&train),
        test_actions: test,
        train_actions: train,
    };
    debug_assert!(split.check(&metadata).is_empty());
    let text = serde_json::to_string_pretty(&split).expect("splits serialise");
    write_atomic(&layout.split(), text.as_bytes())?;
    Ok(split)
}
