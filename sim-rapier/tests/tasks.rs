//! The five tasks on rapier: stable over random actions, sounding, reproducible from a seed,
//! the arm following the controller, and the first strike where MuJoCo, the reference engine,
//! puts it for the same action and seed.

use aurl_gym::{Assets, Episode, Impact, RobotBackend, TaskId, TaskSpec, trajectory};
use aurl_sim::{SimBackend, SimConfig};
use aurl_sim_rapier::{RapierBackend, RapierConfig};
use aurl_sound::StrikeBodies;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn run<B: RobotBackend>(backend: &mut B, spec: &TaskSpec, action: &[f64], seed: u64) -> Episode {
    backend
        .reset(spec, seed)
        .unwrap_or_else(|e| panic!("{} reset: {e}", spec.name));
    backend
        .execute(&trajectory(spec, action).unwrap())
        .unwrap_or_else(|e| panic!("{} {action:?} seed {seed}: {e}", spec.name))
}

fn strikes(spec: &TaskSpec, episode: &Episode) -> Vec<Impact> {
    let strikes = StrikeBodies::of(&Assets::Embedded, spec.id).unwrap();
    episode
        .contacts
        .as_ref()
        .unwrap()
        .strikes(|name| strikes.contains(name))
        .copied()
        .collect()
}

fn rapier() -> RapierBackend {
    RapierBackend::new(RapierConfig {
        keep_contact_samples: false,
        ..RapierConfig::default()
    })
}

/// Four random actions per task: finite, one channel per microphone, sounding, and striking in
/// at least three of the four (MuJoCo's random actions strike in 49 of 50).
#[test]
fn random_actions_of_every_task_run_and_strike() {
    let mut backend = rapier();
    for task in TaskId::ALL {
        let spec = task.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(2000 + task as u64);
        let mut struck = 0;
        for k in 0..4 {
            let action = spec.sample_action(&mut rng);
            let episode = run(&mut backend, &spec, &action, k);
            assert!(
                episode.joints.samples.iter().all(|s| s
                    .q
                    .iter()
                    .chain(&s.qd)
                    .all(|v| v.is_finite()))
            );
            let audio = episode.audio.as_ref().expect("sound is on");
            assert_eq!(audio.channels.len(), spec.microphones.len(), "{task}");
            assert!(
                audio.channels.iter().flatten().all(|x| x.is_finite()),
                "{task}"
            );
            if !strikes(&spec, &episode).is_empty() {
                struck += 1;
                assert!(
                    audio.peak_dbfs().iter().any(|p| *p > -80.0),
                    "{task}, action {action:?}: strikes but no sound"
                );
            }
        }
        assert!(struck >= 3, "{task}: {struck} of 4 random actions struck");
    }
}

/// One seed gives one episode, to the bit, whatever ran before; another seed another.
#[test]
fn seeds_reproduce_and_repeats_differ() {
    let mut backend = rapier();
    let spec = TaskId::Rattling.spec();
    let action = [0.8, 7.0, 4.0];
    let a = run(&mut backend, &spec, &action, 11);
    let _ = run(&mut backend, &TaskId::Swatting.spec(), &[0.2, 1.4, 3.0], 1);
    let b = run(&mut backend, &spec, &action, 11);
    assert_eq!(a, b, "same seed, same episode");
    let c = run(&mut backend, &spec, &action, 12);
    assert_ne!(a.contacts, c.contacts, "another seed differs");
}

/// The servos follow the controller model as MuJoCo's do: the elbow reaches each commanded
/// speed, and every joint tracks its reference within a few milliradians, the wrists carrying
/// the tool's weight (which the controller does not compensate) to the end of the recording.
#[test]
fn the_arm_tracks_the_controller() {
    for (task, action) in [
        (TaskId::Rattling, vec![1.0, 8.0, 4.0]),
        (
            TaskId::StrikingHorizontal,
            TaskId::StrikingHorizontal.spec().action_space.center(),
        ),
    ] {
        let spec = task.spec();
        let episode = run(&mut rapier(), &spec, &action, 3);
        let mut peak = 0.0_f64;
        for s in &episode.joints.samples {
            peak = peak.max(s.qd[2].abs());
            for j in 0..6 {
                assert!(
                    (s.q[j] - s.q_target[j]).abs() < 0.005,
                    "{task}: joint {j}'s error at {}: {}",
                    s.t,
                    s.q[j] - s.q_target[j]
                );
            }
        }
        // At rest at the end, the servos hold the reference within half a milliradian
        // (with the tool's weight applied as a growing torque, the wrists sagged 3-4 mrad).
        let last = episode.joints.samples.last().unwrap();
        for j in 0..6 {
            let error = last.q[j] - last.q_target[j];
            assert!(
                error.abs() < 5e-4,
                "{task}: joint {j} rests {error} rad off its reference"
            );
        }
        if task == TaskId::Rattling {
            assert_eq!(episode.timing.row_ends.len(), 4);
            assert!(
                (peak - 1.0).abs() < 0.05,
                "the elbow reaches 1 rad/s: {peak}"
            );
        }
    }
}

/// The engines agree where the physics leaves no room: the first strike of a swat and of a
/// vertical strike comes at the same time, speed and place on both (the arm's and the tool's
/// dynamics), for the same action and seed.
#[test]
fn the_first_strike_is_where_mujoco_puts_it() {
    let mut mujoco = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    let mut backend = rapier();
    for (task, action) in [
        (TaskId::Swatting, vec![0.2, 1.4, 3.0]),
        (
            TaskId::StrikingVertical,
            vec![0.1, 0.6, 0.6, -0.3, 1.5, 1.5, 3.7],
        ),
    ] {
        let spec = task.spec();
        let (m, r) = (
            run(&mut mujoco, &spec, &action, 3),
            run(&mut backend, &spec, &action, 3),
        );
        let (m, r) = (strikes(&spec, &m)[0], strikes(&spec, &r)[0]);
        assert!(
            (m.onset - r.onset).abs() < 0.02,
            "{task}: onset {} here, {} in MuJoCo",
            r.onset,
            m.onset
        );
        assert!(
            (m.approach_speed - r.approach_speed).abs() < 0.15 * m.approach_speed,
            "{task}: approach {} m/s here, {} in MuJoCo",
            r.approach_speed,
            m.approach_speed
        );
        let apart = (0..3)
            .map(|k| (m.position[k] - r.position[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(apart < 0.02, "{task}: the strikes land {apart} m apart");
    }
}

/// Execute before a reset, or for another task than the reset's, is an error that says so.
#[test]
fn execute_needs_a_reset_for_the_same_task() {
    let mut backend = rapier();
    let swat = TaskId::Swatting.spec();
    let t = trajectory(&swat, &[0.0, 1.4, 3.0]).unwrap();
    assert!(
        backend
            .execute(&t)
            .unwrap_err()
            .to_string()
            .contains("reset")
    );
    backend.reset(&TaskId::Rattling.spec(), 0).unwrap();
    let error = backend.execute(&t).unwrap_err().to_string();
    assert!(
        error.contains("swatting") && error.contains("rattling"),
        "{error}"
    );
}
