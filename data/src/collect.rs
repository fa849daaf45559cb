//! The collector: draws unique actions, executes each several times with a reset between, and
//! writes every episode into a dataset directory ([`crate::dataset`]), resumably. It knows only
//! `aurl_gym`'s traits: the same code drives the simulator (several backends in parallel, one
//! per worker) and a real robot (one).

use crate::dataset::durable::collection_durability;
use crate::dataset::{
    DatasetError, DatasetLock, FORMAT, FORMAT_VERSION, Flusher, FrameSpec, Layout, Metadata,
    Planned, Record, Shard, episode_ids, limits, open_for_writing, write_episode, write_frames,
    write_manifest,
};
use crate::record::{Expected, record_episode};
use crate::workers::for_each_parallel;
use aurl_gym::{Draws, RobotBackend, TaskSpec, Variation};
use rand::SeedableRng;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CollectError {
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The backend failed on one episode; nothing was written for it. `fault` says whether the
    /// robot stopped (and why) rather than the software failing.
    #[error("episode {episode} (action {action_id}, repeat {repeat}): {stage}: {source}")]
    Episode {
        episode: usize,
        action_id: usize,
        repeat: usize,
        stage: &'static str,
        fault: Option<aurl_gym::Fault>,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("backend: {source}")]
    Backend {
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("{0}")]
    Config(String),
}

impl CollectError {
    /// Whether it is another process's lock on the dataset it writes.
    pub fn is_locked(&self) -> bool {
        matches!(self, CollectError::Dataset(e) if e.is_locked())
    }
}

/// What to collect.
#[derive(Clone, Debug)]
pub struct Plan {
    pub spec: TaskSpec,
    pub actions: usize,
    pub repeats: usize,
    pub seed: u64,
    pub shard: Shard,
    /// Parallel workers (each with its own backend); 1 for a real robot.
    pub jobs: usize,
    /// The command line, for the metadata.
    pub command: String,
    /// Parameters drawn afresh for every episode (`--randomize`), if any.
    pub variation: Option<Variation>,
    /// The frames to film and store with every episode (`--frames N`), if any.
    pub frames: Option<FrameSpec>,
}

/// `n` distinct actions drawn uniformly from the task's action space (integer dimensions
/// inclusive), reproducibly from `seed`. Every task has a continuous dimension, so repeated
/// draws are vanishingly rare; a bounded number of tries keeps a space without one (an edited
/// task) from looping for ever.
pub fn draw_actions(spec: &TaskSpec, n: usize, seed: u64) -> Result<Vec<Vec<f64>>, CollectError> {
    limits::within("actions", n, 0, limits::MAX_ACTIONS).map_err(CollectError::Config)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut seen = BTreeSet::new();
    let mut actions = Vec::with_capacity(n);
    let mut tries = 0usize;
    while actions.len() < n {
        tries += 1;
        if tries > 100 * n + 1000 {
            return Err(CollectError::Config(format!(
                "{} has fewer than {n} distinct actions",
                spec.name
            )));
        }
        let action = spec.sample_action(&mut rng);
        let key: Vec<u64> = action.iter().map(|v| v.to_bits()).collect();
        if seen.insert(key) {
            actions.push(action);
        }
    }
    Ok(actions)
}

/// The seed of episode `episode` of a collection seeded with `seed`: independent of which
/// worker runs it and when (SplitMix64 of the pair).
pub fn episode_seed(seed: u64, episode: usize) -> u64 {
    let mut z = seed ^ (episode as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// What a collection run did.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Episodes the directory should hold when complete.
    pub total: usize,
    /// Already there when the run started (a resume).
    pub resumed: usize,
    /// Written by this run.
    pub collected: usize,
    /// Episodes of the directory whose program ended in a fault (a protective stop).
    pub faults: usize,
    /// Episodes that were there but damaged (a partial row, a missing or changed WAV) and
    /// were recorded again, each with why.
    pub redone: Vec<String>,
}

/// Collects `plan` into `dir` with backends from `make_backend` (called once per worker),
/// resuming what an earlier run of the same plan left there. `progress(done, total)` is called
/// after every episode. The manifest is written once every episode is present.
pub fn collect<B, F>(
    dir: &Path,
    plan: &Plan,
    make_backend: F,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Summary, CollectError>
where
    B: RobotBackend + Send,
    F: Fn() -> Result<B, B::Error>,
{
    // Bounds first, so that an absurd plan fails before any backend starts.
    limits::check_plan(
        plan.actions,
        plan.repeats,
        plan.shard.count(),
        ["--actions", "--repeats"],
    )
    .and_then(|()| limits::within("--jobs", plan.jobs, 1, limits::MAX_JOBS))
    .map_err(CollectError::Config)?;
    let layout = Layout::new(dir);
    let _lock = DatasetLock::exclusive(dir, &plan.command)?;
    let actions = draw_actions(&plan.spec, plan.actions, plan.seed)?;
    let backend_error = |e: B::Error| CollectError::Backend {
        source: Box::new(e),
    };
    let mut backends = Vec::with_capacity(plan.jobs);
    for _ in 0..plan.jobs {
        backends.push(make_backend().map_err(backend_error)?);
    }
    // Every backend films what the dataset stores, or the collection stops before it starts.
    if let Some(frames) = &plan.frames {
        let request = frames
            .check()
            .and_then(|()| frames.request(plan.spec.clip_seconds))
            .map_err(|e| CollectError::Config(format!("--frames: {e}")))?;
        for backend in &mut backends {
            backend
                .film(Some(&request))
                .map_err(|e| CollectError::Config(format!("--frames: {e}")))?;
        }
    }
    // One rate for the dataset: what the backends record.
    let sample_rate = backends[0].sample_rate();
    if let Some(other) = backends
        .iter()
        .map(|b| b.sample_rate())
        .find(|&r| r != sample_rate)
    {
        return Err(CollectError::Config(format!(
            "the backends record at {sample_rate} Hz and {other} Hz; a dataset has one rate"
        )));
    }
    let metadata = Metadata {
        format: FORMAT.into(),
        version: FORMAT_VERSION,
        task: plan.spec.name.into(),
        action_names: plan.spec.action_space.names.clone(),
        backend: backends[0].name().into(),
        backend_settings: backends[0].describe(&plan.spec).map_err(backend_error)?,
        sample_rate,
        microphones: plan
            .spec
            .microphones
            .iter()
            .map(|m| m.to_string())
            .collect(),
        clip_samples: (plan.spec.clip_seconds * f64::from(sample_rate)).round() as usize,
        actions: plan.actions,
        repeats: plan.repeats,
        seed: Some(plan.seed),
        shard: plan.shard,
        software: format!("aurl {}", env!("CARGO_PKG_VERSION")),
        command: plan.command.clone(),
        variation: plan.variation.clone(),
        frames: plan.frames,
    };
    // Every drawn name is one the backend can apply, before anything is written (and the
    // defaults back again).
    if let Some(variation) = &plan.variation {
        let vary = |backend: &mut B, draws: &Draws| {
            backend
                .vary(&plan.spec, variation, draws)
                .map_err(|e| CollectError::Config(format!("--randomize: {e}")))
        };
        vary(&mut backends[0], &variation.draw(plan.seed))?;
        vary(&mut backends[0], &Draws::new())?;
    }
    let planned = |episode: usize| Planned {
        action: actions[episode / plan.repeats].clone(),
        seed: Some(episode_seed(plan.seed, episode)),
    };
    let resume = open_for_writing(&layout, &metadata, &planned)?;
    let todo = resume.todo;
    let total = episode_ids(&metadata).count();
    let resumed = total - todo.len();
    progress(resumed, total);
    let done = AtomicUsize::new(resumed);
    // Episodes are written unsynced and synced in the background; the manifest only once all
    // are on disk (`crate::dataset::durable`).
    let flusher = Flusher::start(&layout.root);
    let collected = for_each_parallel(
        backends,
        &todo,
        |backend, &episode| run_episode(backend, plan, &metadata, &layout, &actions, episode),
        &|| progress(done.fetch_add(1, Ordering::Relaxed) + 1, total),
    );
    let flushed = flusher.finish();
    collected?;
    flushed?;
    let records = write_manifest(&layout, &metadata)?;
    Ok(Summary {
        total,
        resumed,
        collected: todo.len(),
        faults: records.iter().filter(|r| r.fault.is_some()).count(),
        redone: resume.redone,
    })
}

fn run_episode<B: RobotBackend>(
    backend: &mut B,
    plan: &Plan,
    metadata: &Metadata,
    layout: &Layout,
    actions: &[Vec<f64>],
    episode: usize,
) -> Result<(), CollectError> {
    let (action_id, repeat) = (episode / plan.repeats, episode % plan.repeats);
    let action = &actions[action_id];
    let seed = episode_seed(plan.seed, episode);
    let variation = plan.variation.as_ref().map(|v| (v, v.draw(seed)));
    if let Some((variation, draws)) = &variation {
        backend
            .vary(&plan.spec, variation, draws)
            .map_err(|e| CollectError::Episode {
                episode,
                action_id,
                repeat,
                stage: "vary",
                fault: None,
                source: Box::new(e),
            })?;
    }
    let expected = Expected {
        sample_rate: metadata.sample_rate,
        microphones: metadata.microphones.len(),
        clip_samples: metadata.clip_samples,
    };
    let (result, audio) =
        record_episode(backend, &plan.spec, action, seed, &expected).map_err(|e| {
            CollectError::Episode {
                episode,
                action_id,
                repeat,
                stage: e.stage,
                fault: e.fault,
                source: e.source,
            }
        })?;
    let mut record = Record {
        episode,
        action_id,
        repeat,
        action: action.clone(),
        seed: Some(seed),
        audio: String::new(),
        sha256: String::new(),
        duration_s: 0.0,
        program_start_s: Some(result.timing.program_start),
        program_end_s: Some(result.timing.program_end),
        fault: result.timing.fault.clone(),
        peak_dbfs: Vec::new(),
        contacts: backend.summarize(&result),
        source: None,
        variation: variation.map(|(_, draws)| draws),
        frames: Vec::new(),
    };
    // The frames before the WAV and row: the row's presence still means all is there.
    if let Some(spec) = &metadata.frames {
        let frames = result
            .frames
            .as_ref()
            .ok_or_else(|| CollectError::Episode {
                episode,
                action_id,
                repeat,
                stage: "filming",
                fault: None,
                source: "the backend returned no frames".into(),
            })?;
        record.frames = write_frames(layout, episode, spec, frames, collection_durability())?;
    }
    write_episode(layout, &mut record, &audio, collection_durability())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actions_are_unique_reproducible_and_in_the_space() {
        let spec = aurl_gym::TaskId::StrikingHorizontal.spec();
        let a = draw_actions(&spec, 200, 3).unwrap();
        assert_eq!(a, draw_actions(&spec, 200, 3).unwrap());
        assert_ne!(a, draw_actions(&spec, 200, 4).unwrap());
        let distinct: BTreeSet<Vec<u64>> = a
            .iter()
            .map(|x| x.iter().map(|v| v.to_bits()).collect())
            .collect();
        assert_eq!(distinct.len(), 200);
        assert!(a.iter().all(|x| spec.check_action(x).is_ok()));
    }

    #[test]
    fn episode_seeds_differ_and_depend_only_on_the_pair() {
        let seeds: BTreeSet<u64> = (0..10_000).map(|e| episode_seed(42, e)).collect();
        assert_eq!(seeds.len(), 10_000);
        assert_eq!(episode_seed(42, 17), episode_seed(42, 17));
        assert_ne!(episode_seed(42, 17), episode_seed(43, 17));
    }

    #[test]
    fn shards_split_actions_and_parse() {
        let s: Shard = "1/3".parse().unwrap();
        assert!(s.holds(1) && s.holds(4) && !s.holds(2));
        assert!("3/3".parse::<Shard>().is_err());
        assert!("0/0".parse::<Shard>().is_err());
        let e = serde_json::from_str::<Shard>(r#"{"index": 0, "count": 0}"#).unwrap_err();
        assert!(e.to_string().contains("0/0"), "{e}");
        assert!("a/3".parse::<Shard>().unwrap_err().contains("\"a\""));
    }
}
