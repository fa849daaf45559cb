//! `gap::compare` on datasets whose difference is known, because a backend of this test made
//! them: strikes of decaying modes, timed and pitched by the action, jittered by the episode's
//! seed. The same collection at half the gain must differ by 6.02 dB in every level and mel
//! band and by nothing else; with its modes 50 cents sharp, by 50 cents.

use aurl_data::collect::{Plan, collect};
use aurl_data::dataset::{Layout, Shard};
use aurl_data::gap::{self, GapError, PairFigures};
use aurl_gym::{Audio, Episode, JointLog, RobotBackend, TaskId, TaskSpec, Timing, Trajectory};
use rand::{RngExt, SeedableRng};
use std::path::PathBuf;

/// Modal strikes: the action sets the pitch and the strikes' times and count; the seed jitters
/// the times by up to 2 ms and draws a noise floor 60 dB under full scale.
struct Modal {
    gain: f32,
    pitch: f64,
    seed: u64,
    spec: TaskSpec,
}

#[derive(Debug, thiserror::Error)]
#[error("never")]
struct Never;

impl aurl_gym::BackendFailure for Never {
    fn fault(&self) -> Option<&aurl_gym::Fault> {
        None
    }
}

const RATE: u32 = 44_100;
const MODES: [(f64, f64, f64); 3] = [(1.0, 0.3, 8.0), (2.76, 0.15, 15.0), (5.4, 0.08, 25.0)];

impl RobotBackend for Modal {
    type Error = Never;

    fn name(&self) -> &str {
        "modal-test"
    }

    fn sample_rate(&self) -> u32 {
        RATE
    }

    fn reset(&mut self, _task: &TaskSpec, seed: u64) -> Result<(), Never> {
        self.seed = seed;
        Ok(())
    }

    fn execute(&mut self, trajectory: &Trajectory) -> Result<Episode, Never> {
        let u = self.spec.action_space.normalise(&trajectory.action);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let base = (300.0 + 500.0 * u[0]) * self.pitch;
        let strikes = 1 + (2.0 * u[1]).round() as usize;
        let onsets: Vec<f64> = (0..strikes)
            .map(|k| 0.3 + 0.5 * u[2] + 0.6 * k as f64 + rng.random_range(-0.002..0.002))
            .collect();
        let samples = (self.spec.clip_seconds * f64::from(RATE)) as usize;
        let mut first = vec![0.0f32; samples];
        for (n, s) in first.iter_mut().enumerate() {
            let t = n as f64 / f64::from(RATE);
            let mut v = 1e-3 * rng.random_range(-1.0..1.0);
            for &onset in onsets.iter().filter(|&&o| t >= o) {
                let age = t - onset;
                for (ratio, amplitude, decay) in MODES {
                    v += amplitude
                        * (-decay * age).exp()
                        * (std::f64::consts::TAU * base * ratio * age).sin();
                }
            }
            *s = self.gain * v as f32;
        }
        // Each further microphone hears the same at half the level of the one before.
        let channels: Vec<Vec<f32>> = (0..self.spec.channels())
            .map(|m| first.iter().map(|v| v * 0.5f32.powi(m as i32)).collect())
            .collect();
        Ok(Episode {
            task: trajectory.task,
            action: trajectory.action.clone(),
            seed: self.seed,
            audio: Some(Audio {
                sample_rate: RATE,
                channel_names: self
                    .spec
                    .microphones
                    .iter()
                    .map(|m| m.to_string())
                    .collect(),
                channels,
            }),
            joints: JointLog::default(),
            contacts: None,
            timing: Timing {
                program_start: 0.1,
                program_end: 2.0,
                duration: self.spec.clip_seconds,
                ..Timing::default()
            },
            frames: None,
        })
    }

    fn stop(&mut self) -> Result<(), Never> {
        Ok(())
    }

    fn describe(&self, _task: &TaskSpec) -> Result<serde_json::Value, Never> {
        Ok(serde_json::json!({ "gain": self.gain, "pitch": self.pitch }))
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aurl-gap-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Six actions, two repeats each, of swatting (two microphones) at `gain` and `pitch`.
fn dataset(name: &str, gain: f32, pitch: f64, task: TaskId) -> PathBuf {
    let dir = scratch(name);
    let spec = task.spec();
    let plan = Plan {
        spec: spec.clone(),
        actions: 6,
        repeats: 2,
        seed: 11,
        shard: Shard::new(0, 1).unwrap(),
        jobs: 2,
        command: "gap test".into(),
        variation: None,
        frames: None,
    };
    collect(
        &dir,
        &plan,
        || {
            Ok::<_, Never>(Modal {
                gain,
                pitch,
                seed: 0,
                spec: spec.clone(),
            })
        },
        &|_, _| {},
    )
    .expect("the collection");
    dir
}

fn same_episode(gap: &gap::Gap) -> Vec<&PairFigures> {
    gap.pairs
        .iter()
        .filter(|p| p.episode_a == p.episode_b)
        .collect()
}

#[test]
fn half_the_gain_is_6_db_in_every_level_and_band_and_nothing_else() {
    let a = dataset("loud", 1.0, 1.0, TaskId::Swatting);
    let b = dataset("quiet", 0.5, 1.0, TaskId::Swatting);
    let gap = gap::compare(&a, &b, 2, &|_, _| {}).unwrap();
    assert_eq!(gap.action_pairs.len(), 6);
    assert!(
        gap.action_pairs
            .iter()
            .all(|p| p.exact && p.action_a == p.action_b)
    );
    // Every repeat of one side against every repeat of the other.
    assert_eq!(gap.pairs.len(), 6 * 2 * 2);
    assert_eq!((gap.clips_a.len(), gap.clips_b.len()), (12, 12));
    let six = 20.0 * 2f64.log10();
    for p in same_episode(&gap) {
        for d in &p.rms_difference_db {
            assert!((d + six).abs() < 0.01, "{p:?}");
        }
        assert!((p.log_mel_l1_db - six).abs() < 0.05, "{p:?}");
        assert_eq!(p.first_strike_difference_s, Some(0.0), "{p:?}");
        assert_eq!(p.strike_difference, 0, "{p:?}");
        assert!(p.centroid_difference_cents.unwrap().abs() < 1.0, "{p:?}");
        assert_eq!(p.modes_matched, p.modes_a, "{p:?}");
        assert!(p.modes_a >= 2 * 3, "three modes on each microphone: {p:?}");
        assert!(p.mode_error_cents.unwrap() < 0.5, "{p:?}");
        assert!((p.mode_decay_ratio.unwrap() - 1.0).abs() < 0.02, "{p:?}");
    }
    // What a clip has: the strikes the action sets, the second microphone 6 dB down, and the
    // modes' decays as they ring (fitted before the next strike where there is one).
    for clip in &gap.clips_a {
        assert!((clip.level_difference_db[0] + six).abs() < 0.01, "{clip:?}");
        assert!((1..=3).contains(&clip.strikes), "{clip:?}");
        let mut modes = clip.modes[0].clone();
        modes.sort_by(|x, y| x.frequency_hz.total_cmp(&y.frequency_hz));
        for (mode, (_, _, decay)) in modes.iter().zip(MODES) {
            let fitted = mode
                .decay_per_s
                .unwrap_or_else(|| panic!("a resolved decay: {clip:?}"));
            assert!(
                (fitted / decay - 1.0).abs() < 0.05,
                "{decay} fitted as {fitted}: {clip:?}"
            );
        }
    }
    assert!(
        gap.clips_a.iter().any(|c| c.strikes > 1),
        "a clip with a next strike"
    );
    // Actions sound further apart than repeats do, on both sides.
    for side in [&gap.a, &gap.b] {
        let random = side.random_pairs.expect("repeats that differ");
        assert!(random.median > 1.0, "{side:?}");
    }
    // The files, and their rows.
    let out = scratch("out");
    gap::files::write(&gap, &out).unwrap();
    let clips = std::fs::read_to_string(out.join(gap::files::CLIPS_CSV)).unwrap();
    assert_eq!(clips.lines().count(), 1 + 24);
    assert!(clips.starts_with("side,episode,action_id,repeat,rms_dbfs.0,rms_dbfs.1,"));
    let pairs = std::fs::read_to_string(out.join(gap::files::PAIRS_CSV)).unwrap();
    assert_eq!(pairs.lines().count(), 1 + 24);
    let json: gap::Gap =
        serde_json::from_slice(&std::fs::read(out.join(gap::files::GAP_JSON)).unwrap()).unwrap();
    assert_eq!(json.pairs.len(), gap.pairs.len());
}

#[test]
fn modes_50_cents_sharp_are_50_cents_off() {
    let a = dataset("in-tune", 1.0, 1.0, TaskId::Swatting);
    let b = dataset("sharp", 1.0, 2f64.powf(50.0 / 1200.0), TaskId::Swatting);
    let gap = gap::compare(&a, &b, 2, &|_, _| {}).unwrap();
    for p in same_episode(&gap) {
        let error = p.mode_error_cents.expect("matched modes");
        assert!((error - 50.0).abs() < 2.0, "{p:?}");
        assert_eq!(p.modes_matched, p.modes_a, "{p:?}");
        assert!(
            (p.centroid_difference_cents.unwrap() - 50.0).abs() < 5.0,
            "{p:?}"
        );
        assert_eq!(p.strike_difference, 0);
    }
}

#[test]
fn datasets_of_two_tasks_or_a_damaged_one_are_refused_by_name() {
    let a = dataset("swatting", 1.0, 1.0, TaskId::Swatting);
    let b = dataset("shaking", 1.0, 1.0, TaskId::Shaking);
    let e = gap::compare(&a, &b, 1, &|_, _| {}).unwrap_err();
    assert!(matches!(e, GapError::Tasks { .. }), "{e}");
    assert!(
        e.to_string().contains("swatting") && e.to_string().contains("shaking"),
        "{e}"
    );
    // One byte of a WAV changed: the checksum no longer holds.
    let wav = Layout::new(&b).audio(0);
    let mut bytes = std::fs::read(&wav).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&wav, bytes).unwrap();
    let e = gap::compare(&b, &b, 1, &|_, _| {}).unwrap_err();
    assert!(matches!(e, GapError::Unverified { .. }), "{e}");
    assert!(e.to_string().contains(&b.display().to_string()), "{e}");
}
