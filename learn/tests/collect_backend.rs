//! The collector against a backend that is neither the simulator nor a robot: what reaches the
//! collector when a backend fails is typed (a robot's fault stays a fault), the arm is stopped
//! before the error goes up, nothing is written for the failed episode, and a recording at
//! another rate than the backend declares is refused, never relabelled.

use aurl_gym::{
    Audio, BackendFailure, Episode, Fault, JointLog, RobotBackend, TaskId, TaskSpec, Timing,
    Trajectory,
};
use aurl_learn::collect::{CollectError, Plan, collect};
use aurl_learn::dataset::Shard;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Debug, thiserror::Error)]
#[error("the robot stopped: {0}")]
struct Stopped(Fault);

impl BackendFailure for Stopped {
    fn fault(&self) -> Option<&Fault> {
        Some(&self.0)
    }
}

/// Records silence; its `execute` number `fail_at` fails with an emergency stop.
struct Scripted {
    declared_rate: u32,
    recorded_rate: u32,
    fail_at: Option<usize>,
    executed: usize,
    stops: Arc<AtomicUsize>,
    seed: u64,
}

impl RobotBackend for Scripted {
    type Error = Stopped;

    fn name(&self) -> &str {
        "scripted"
    }

    fn sample_rate(&self) -> u32 {
        self.declared_rate
    }

    fn reset(&mut self, _task: &TaskSpec, seed: u64) -> Result<(), Stopped> {
        self.seed = seed;
        Ok(())
    }

    fn execute(&mut self, trajectory: &Trajectory) -> Result<Episode, Stopped> {
        self.executed += 1;
        if self.fail_at == Some(self.executed) {
            return Err(Stopped(Fault::EmergencyStop {
                detail: "the teach pendant's button".into(),
            }));
        }
        let spec = trajectory.task.spec();
        let samples = (spec.clip_seconds * f64::from(self.recorded_rate)) as usize;
        Ok(Episode {
            task: trajectory.task,
            action: trajectory.action.clone(),
            seed: self.seed,
            audio: Some(Audio {
                sample_rate: self.recorded_rate,
                channel_names: spec.microphones.iter().map(|m| m.to_string()).collect(),
                channels: vec![vec![0.0; samples]; spec.channels()],
            }),
            joints: JointLog::default(),
            contacts: None,
            timing: Timing {
                program_start: 0.1,
                program_end: 1.0,
                duration: spec.clip_seconds,
                ..Timing::default()
            },
            frames: None,
        })
    }

    fn stop(&mut self) -> Result<(), Stopped> {
        self.stops.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }

    fn describe(&self, _task: &TaskSpec) -> Result<serde_json::Value, Stopped> {
        Ok(serde_json::json!({ "scripted": true }))
    }
}

impl Scripted {
    fn new(
        declared_rate: u32,
        recorded_rate: u32,
        fail_at: Option<usize>,
        stops: Arc<AtomicUsize>,
    ) -> Self {
        Scripted {
            declared_rate,
            recorded_rate,
            fail_at,
            executed: 0,
            stops,
            seed: 0,
        }
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "aurl-collect-backend-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn plan(actions: usize) -> Plan {
    Plan {
        spec: TaskId::Swatting.spec(),
        actions,
        repeats: 1,
        seed: 3,
        shard: Shard::new(0, 1).unwrap(),
        jobs: 1,
        command: "test".into(),
        variation: None,
        frames: None,
    }
}

#[test]
fn an_emergency_stop_reaches_the_collector_as_one_and_stops_the_arm() {
    let dir = scratch("estop");
    let stops = Arc::new(AtomicUsize::new(0));
    let err = collect(
        &dir,
        &plan(4),
        || Ok(Scripted::new(44_100, 44_100, Some(3), stops.clone())),
        &|_, _| {},
    )
    .unwrap_err();
    match &err {
        CollectError::Episode {
            episode,
            stage,
            fault: Some(Fault::EmergencyStop { .. }),
            ..
        } => {
            assert_eq!((*episode, *stage), (2, "execute"), "{err}");
        }
        other => panic!("an emergency stop must arrive as one: {other}"),
    }
    assert!(err.to_string().contains("emergency stop"), "{err}");
    assert_eq!(stops.load(Ordering::SeqCst), 1, "the arm is stopped once");
    // The episodes before it are written; the stopped one is not.
    let written = |k: usize| dir.join(format!("episodes/{k:06}.wav")).exists();
    assert!(written(0) && written(1) && !written(2) && !written(3));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_at_another_rate_than_declared_is_refused_not_relabelled() {
    let dir = scratch("rate");
    let err = collect(
        &dir,
        &plan(2),
        || {
            Ok(Scripted::new(
                44_100,
                48_000,
                None,
                Arc::new(AtomicUsize::new(0)),
            ))
        },
        &|_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("48000 Hz") && err.contains("44100 Hz"),
        "{err}"
    );
    assert!(!dir.join("episodes/000000.wav").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_dataset_says_the_rate_its_backend_records() {
    let dir = scratch("48k");
    collect(
        &dir,
        &plan(2),
        || {
            Ok(Scripted::new(
                48_000,
                48_000,
                None,
                Arc::new(AtomicUsize::new(0)),
            ))
        },
        &|_, _| {},
    )
    .unwrap();
    let metadata: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(metadata["sample_rate"], 48_000);
    assert_eq!(metadata["clip_samples"], 4 * 48_000);
    assert_eq!(metadata["backend_settings"]["scripted"], true);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The search checks its own settings: a population of one is refused before any episode
/// runs, whoever calls it.
#[test]
fn the_search_refuses_settings_it_cannot_search_with_before_it_moves_the_robot() {
    use aurl_learn::eval::EvalError;
    use aurl_learn::eval::search::{SearchConfig, search_one};
    use aurl_learn::record::Expected;
    let spec = aurl_gym::TaskId::Swatting.spec();
    let mut backend = Scripted::new(44_100, 44_100, None, Arc::new(AtomicUsize::new(0)));
    let expected = Expected {
        sample_rate: 44_100,
        microphones: 2,
        clip_samples: 44_100,
    };
    let desired = aurl_gym::Audio {
        sample_rate: 44_100,
        channel_names: vec!["a".into(), "b".into()],
        channels: vec![vec![0.0; 44_100]; 2],
    };
    let config = SearchConfig {
        budget: 8,
        population: 1,
        elite: 0.25,
        seed: 0,
    };
    match search_one(&mut backend, &spec, &desired, &expected, &config, 0) {
        Err(EvalError::Config(why)) => assert!(why.contains("population 1"), "{why}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(backend.executed, 0);
}

/// A backend with nothing to vary (a robot's) refuses a randomised collection by name, before
/// it executes anything or writes an episode.
#[test]
fn a_backend_that_cannot_vary_refuses_a_randomised_collection_before_it_moves() {
    let dir = scratch("vary");
    let variation = aurl_gym::Variation::parse(
        std::path::Path::new("vary.toml"),
        "[randomize]\n\"mass:ball\" = { scale = [0.9, 1.1] }\n",
    )
    .unwrap();
    let stops = Arc::new(AtomicUsize::new(0));
    let err = collect(
        &dir,
        &Plan {
            variation: Some(variation),
            ..plan(2)
        },
        || Ok(Scripted::new(44_100, 44_100, None, stops.clone())),
        &|_, _| {},
    )
    .unwrap_err();
    assert!(
        matches!(&err, CollectError::Config(why) if why.contains("--randomize") && why.contains("cannot vary")),
        "{err}"
    );
    assert!(!dir.join("episodes/000000.wav").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}
