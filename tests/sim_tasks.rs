//! The five tasks moving in simulation: stability over the action spaces, strikes where the
//! cells were placed for them, sound sources that follow the motion, and reproducibility.

mod common;

use aurl_gym::{RobotBackend, TaskId, trajectory};
use aurl_sim::{SimBackend, SimConfig};
use common::{run, strikes};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// 50 random actions per task: each runs without a non-finite state or MuJoCo warning
/// (`execute` fails on either), none ends in a protective stop, the swatter never goes on
/// striking after the arm has stopped, and at most one is silent: the cells were placed, and
/// the tools mounted, so that every task's random actions sound (README gives the fractions).
#[test]
fn fifty_random_actions_per_task_are_stable_and_strike() {
    let mut backend = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    for task in TaskId::ALL {
        let spec = task.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + task as u64);
        let mut struck = 0;
        for k in 0..50 {
            let action = spec.sample_action(&mut rng);
            let episode = run(&mut backend, &spec, &action, k);
            assert!(
                episode.joints.samples.iter().all(|s| s
                    .q
                    .iter()
                    .chain(&s.qd)
                    .all(|v| v.is_finite()))
            );
            assert!(
                episode.timing.fault.is_none(),
                "{task}, action {action:?}: {:?}",
                episode.timing.fault
            );
            let s = strikes(&spec, &episode);
            if task == TaskId::Swatting {
                let end = episode.timing.program_end + aurl_gym::LATE_STRIKE_S;
                assert!(
                    s.iter().all(|i| i.onset <= end),
                    "swatting, action {action:?}: strikes after {end} s"
                );
            }
            if !s.is_empty() {
                struck += 1;
            }
        }
        // At most 2 % of random actions silent: one of 50.
        let needed = 49;
        eprintln!("{task}: {struck}/50 random actions struck");
        assert!(
            struck >= needed,
            "{task}: {struck}/50 episodes struck, expected at least {needed}"
        );
    }
}

/// Swatting: the blade lands on the board, and the strike moves monotonically across the board
/// (along -y) as the base speed grows.
#[test]
fn swatting_strike_position_follows_the_base_speed() {
    let spec = TaskId::Swatting.spec();
    let mut backend = SimBackend::new(SimConfig::default());
    let mut last_y = f64::INFINITY;
    for base in [-0.5, -0.3, -0.1, 0.1, 0.3, 0.5] {
        let episode = run(&mut backend, &spec, &[base, 1.4, 3.2], 7);
        let s = strikes(&spec, &episode);
        let first = s
            .first()
            .unwrap_or_else(|| panic!("base {base}: no strike"));
        let c = episode.contacts.as_ref().unwrap();
        let geoms = [
            &c.geoms[first.geom1 as usize],
            &c.geoms[first.geom2 as usize],
        ];
        assert!(
            geoms.iter().any(|g| g.starts_with("swatter_blade")),
            "the blade strikes first: {geoms:?}"
        );
        let y = first.position[1];
        assert!(
            y < last_y - 0.02,
            "base {base}: strike y {y} is not beyond {last_y}"
        );
        last_y = y;
    }
}

/// More oscillations of the rattle and the tambourine make more collisions of the beads and
/// jingles with their shells (summed over a few seeds, as repeats vary).
#[test]
fn more_oscillations_make_more_collisions() {
    let mut backend = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    for (task, few, many) in [(TaskId::Rattling, 2.0, 5.0), (TaskId::Shaking, 3.0, 7.0)] {
        let spec = task.spec();
        let count = |backend: &mut SimBackend, n: f64| -> usize {
            (0..3)
                .map(|seed| strikes(&spec, &run(backend, &spec, &[0.8, 7.0, n], seed)).len())
                .sum()
        };
        let (c_few, c_many) = (count(&mut backend, few), count(&mut backend, many));
        assert!(
            c_few > 0,
            "{task}: the loose parts collide with their shell"
        );
        assert!(
            c_many as f64 > 1.3 * c_few as f64,
            "{task}: {c_many} collisions with n = {many} vs {c_few} with n = {few}"
        );
    }
}

/// The same seed gives the same episode to the bit; another seed gives a slightly different one,
/// as real repeats differ: the strikes come at slightly different times and strengths.
#[test]
fn seeds_reproduce_and_repeats_differ_slightly() {
    let mut backend = SimBackend::new(SimConfig::default());
    for (task, action) in [
        (TaskId::Swatting, vec![0.2, 1.4, 3.0]),
        (
            TaskId::StrikingVertical,
            vec![0.1, 0.6, 0.6, -0.3, 1.5, 1.5, 3.7],
        ),
    ] {
        let spec = task.spec();
        let a = run(&mut backend, &spec, &action, 11);
        let b = run(&mut backend, &spec, &action, 11);
        assert_eq!(a, b, "{task}: same seed, same episode");
        let c = run(&mut backend, &spec, &action, 12);
        assert_ne!(a.contacts, c.contacts, "{task}: another seed differs");
        let (ta, tc) = (strikes(&spec, &a)[0].onset, strikes(&spec, &c)[0].onset);
        assert!(
            (ta - tc).abs() < 0.1,
            "{task}: repeats strike within 0.1 s of each other ({ta} vs {tc})"
        );
        let (ia, ic): (f64, f64) = (
            strikes(&spec, &a).iter().map(|i| i.impulse).sum(),
            strikes(&spec, &c).iter().map(|i| i.impulse).sum(),
        );
        assert!(
            (ia - ic).abs() < 0.5 * ia.max(ic),
            "{task}: repeats strike with similar impulse ({ia} vs {ic})"
        );
    }
}

/// The controller model follows the program: the elbow reaches each commanded speed, the arm
/// tracks its reference closely, and the program ends at rest.
#[test]
fn the_arm_tracks_the_controller() {
    let spec = TaskId::Rattling.spec();
    let mut backend = SimBackend::new(SimConfig::default());
    let episode = run(&mut backend, &spec, &[1.0, 8.0, 4.0], 3);
    assert_eq!(episode.timing.row_ends.len(), 4);
    assert!(episode.timing.program_end > episode.timing.program_start);
    let mut peak = 0.0_f64;
    for s in &episode.joints.samples {
        peak = peak.max(s.qd[2].abs());
        // The joint log's target is the controller's at the tick; the servo lags it by about one
        // physics step of motion, so at 1 rad/s and 8 rad/s^2 a few milliradians.
        assert!(
            (s.q[2] - s.q_target[2]).abs() < 0.005,
            "elbow tracking error at {}: {}",
            s.t,
            s.q[2] - s.q_target[2]
        );
    }
    assert!(
        (peak - 1.0).abs() < 0.05,
        "the elbow reaches 1 rad/s: {peak}"
    );
    let last = episode.joints.samples.last().unwrap();
    assert!(last.qd.iter().all(|v| v.abs() < 0.01));
    assert!(
        (last.t - spec.clip_seconds).abs() < 0.02,
        "the joint log covers the recording"
    );
}

#[test]
fn execute_needs_a_reset_for_the_same_task() {
    let mut backend = SimBackend::new(SimConfig::default());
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
    assert!(
        backend
            .execute(&t)
            .unwrap_err()
            .to_string()
            .contains("rattling")
    );
}

/// Gymnasium's shape over the simulator: reset, one step that terminates, a clear error for a
/// step without a reset and for an action outside the space.
#[test]
fn the_gym_env_drives_the_simulator() {
    use aurl_gym::{Env, EnvError, TaskEnv};
    let mut env = TaskEnv::new(
        TaskId::Swatting.spec(),
        SimBackend::new(SimConfig::default()),
        5,
    );
    assert!(matches!(
        env.step(&[0.0, 1.4, 3.0]),
        Err(EnvError::NeedsReset)
    ));
    let (obs, info) = env.reset(Some(9)).unwrap();
    assert_eq!(info["seed"], 9);
    assert_eq!(obs.joint_positions, TaskId::Swatting.spec().home);
    let e = env.step(&[0.0, 2.0, 3.0]).unwrap_err();
    assert!(e.to_string().contains("shoulder_vel"), "{e}");
    let step = env.step(&[0.0, 1.4, 3.0]).unwrap();
    assert!(step.terminated && !step.truncated);
    assert!(step.info["impacts"].as_u64().unwrap() > 0);
    assert_eq!(env.last_episode().unwrap().seed, 9);
    assert!(
        matches!(env.step(&[0.0, 1.4, 3.0]), Err(EnvError::NeedsReset)),
        "one action per episode"
    );
    assert_eq!(env.action_space().dim(), 3);
    assert_eq!(env.observation_space().channels, 2);
}
