//! The sound of the five simulated tasks: what the microphones record encodes the motion,
//! repeats of one action differ like real repeats do, and the configured gains do not clip.

mod common;

use aurl_gym::{Audio, Episode, TaskId};
use aurl_learn::features::{Extractor, Preset};
use aurl_learn::similarity::{RepeatStats, audio_distance};
use aurl_sim::{Assets, SimBackend, SimConfig};
use aurl_sound::StrikeBodies;
use common::{run, strikes};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn audio(episode: &Episode) -> &Audio {
    episode
        .audio
        .as_ref()
        .expect("the simulator synthesizes sound")
}

/// A simulator keeping the grouped contact events only, not every step's contact samples.
fn events_only_backend() -> SimBackend {
    SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    })
}

/// The episode's first strike on a sounding body.
fn first_strike(spec: &aurl_gym::TaskSpec, episode: &Episode) -> Option<aurl_gym::Impact> {
    strikes(spec, episode).first().copied()
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Every body whose impacts count as a task's strikes rings one of its sound structures, and
/// the recording has one channel per microphone of the task, clip-long.
#[test]
fn every_task_records_its_microphones_and_its_strikes_ring() {
    let mut backend = SimBackend::new(SimConfig::default());
    for task in TaskId::ALL {
        let spec = task.spec();
        let episode = run(&mut backend, &spec, &spec.action_space.center(), 1);
        let sound = backend.sound().unwrap();
        let contacts = episode.contacts.as_ref().unwrap();
        let strike_bodies = StrikeBodies::of(&Assets::Embedded, task).unwrap();
        for body in contacts.bodies.iter().filter(|b| strike_bodies.contains(b)) {
            assert!(
                sound.is_structure_body(body),
                "{}: {body} makes no sound",
                spec.name
            );
        }
        let audio = audio(&episode);
        assert_eq!(audio.channel_names, spec.microphones, "{}", spec.name);
        assert_eq!(audio.len(), (spec.clip_seconds * 44100.0).round() as usize);
        assert!(audio.channels.iter().flatten().all(|v| v.is_finite()));
    }
}

/// Ten random actions, three repeats each: repeats differ (the physics and the sensor vary),
/// and the paper's envelope-DTW distance between repeats is well below that between actions:
/// on average at most 0.75 of it, and between-action distances at least 1.5 standard
/// deviations of the repeats' above their mean (the paper's normalised DTW). The rattle, whose
/// eight beads collide with each other and the shell, is chaotic: its repeats differ almost as
/// much as different actions do (`examples/fidelity.rs` gives the paper's 10 x 5 figure), so its
/// bar is only that repeats are the closer. Seen here (`-- --nocapture` prints them): ratios
/// 0.18 (striking vertically) to 0.53 (shaking), the rattle's 0.75; normalised 2.4 to 6.9, the
/// rattle's 0.77; the paper's real random pairs sit at 3.4 to 8.3 (BENCHMARKS.md).
#[test]
fn repeats_differ_far_less_than_different_actions() {
    let mut backend = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    let mut failures = Vec::new();
    for task in TaskId::ALL {
        let spec = task.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let clips: Vec<Vec<Audio>> = (0..10)
            .map(|_| {
                let action = spec.sample_action(&mut rng);
                (0..3)
                    .map(|r| audio(&run(&mut backend, &spec, &action, 100 + r)).clone())
                    .collect()
            })
            .collect();
        let mut repeats = Vec::new();
        let mut between = Vec::new();
        for (i, a) in clips.iter().enumerate() {
            for r in 0..3 {
                for s in r + 1..3 {
                    assert_ne!(a[r], a[s], "{}: repeats are identical", spec.name);
                    repeats.push(audio_distance(&a[r], &a[s], &spec).unwrap());
                }
            }
            for b in &clips[i + 1..] {
                for r in 0..3 {
                    between.push(audio_distance(&a[r], &b[r], &spec).unwrap());
                }
            }
        }
        let stats = RepeatStats::from_distances(&repeats).unwrap();
        let (rep, spread, btw) = (stats.mean, stats.std, mean(&between));
        let normalised = mean(
            &between
                .iter()
                .map(|&d| stats.normalise(d))
                .collect::<Vec<_>>(),
        );
        println!(
            "{}: repeats {rep:.4} +- {spread:.4}, between actions {btw:.4} (ratio {:.2}, normalised {normalised:.2})",
            spec.name,
            rep / btw
        );
        assert!(rep > 0.0, "{}", spec.name);
        let (ratio_bar, normalised_bar) = match task {
            TaskId::Rattling => (0.9, 0.3),
            _ => (0.75, 1.5),
        };
        if rep >= ratio_bar * btw || normalised < normalised_bar {
            failures.push(format!(
                "{}: repeats {rep} +- {spread} vs between actions {btw}",
                spec.name
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Random actions on every task: the default gains never clip, and the strikes are well above
/// the noise floor.
#[test]
fn default_gains_do_not_clip() {
    let mut backend = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    for task in TaskId::ALL {
        let spec = task.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut peaks = Vec::new();
        for k in 0..12 {
            let action = spec.sample_action(&mut rng);
            let episode = run(&mut backend, &spec, &action, k);
            let audio = audio(&episode);
            assert!(
                audio.clipped_samples().iter().all(|&n| n == 0),
                "{} {action:?}: clipped {:?}",
                spec.name,
                audio.clipped_samples()
            );
            peaks.push(audio.peak_dbfs().into_iter().fold(f64::MIN, f64::max));
        }
        peaks.sort_by(f64::total_cmp);
        println!("{}: peak levels {:.1?} dBFS", spec.name, peaks);
        // The loudest episodes use the converter's range: within 30 dB of full scale.
        assert!(peaks[peaks.len() - 1] > -30.0, "{}: {peaks:?}", spec.name);
    }
}

/// The first strike's arrival at each microphone: the first sample of the strike window above a
/// fifth of the window's peak.
fn arrival(channel: &[f32], onset: f64) -> usize {
    let start = (onset * 44100.0) as usize;
    let window = &channel[start..start + 2205];
    let peak = window.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    start + window.iter().position(|v| v.abs() > 0.2 * peak).unwrap()
}

/// Swatting with base speeds from -0.5 to 0.5 rad/s moves the strike along the board from one
/// microphone towards the other: the time difference of arrival between them moves with it.
#[test]
fn the_swat_position_moves_the_time_difference_monotonically() {
    let spec = TaskId::Swatting.spec();
    let mut backend = SimBackend::new(SimConfig::default());
    let mut last = (f64::NAN, i64::MAX);
    for k in 0..6 {
        let base = -0.5 + 0.2 * f64::from(k);
        let episode = run(&mut backend, &spec, &[base, 1.3, 3.5], 3);
        let first = first_strike(&spec, &episode).expect("every swat strikes");
        let audio = audio(&episode);
        let (left, right) = (
            arrival(&audio.channels[0], first.onset),
            arrival(&audio.channels[1], first.onset),
        );
        let tdoa = left as i64 - right as i64;
        println!(
            "base {base:+.1}: strike y {:+.3} m, left - right {tdoa} samples",
            first.position[1]
        );
        assert!(
            first.position[1] < last.0 || last.0.is_nan(),
            "the strike moves along -y"
        );
        assert!(
            tdoa >= last.1 || last.1 == i64::MAX,
            "base {base}: {tdoa} after {}",
            last.1
        );
        last = (first.position[1], tdoa);
    }
}

/// Swatting, over a sweep of base speeds: the two microphones' level difference in the paper's
/// mel features over the 50 ms after the first strike falls as the strike moves from the left
/// microphone's end of the board to the right's, each step by several times what two repeats
/// differ, and by more than 6 dB over the sweep. Seen here: +6.8 dB at base -0.5 rad/s to
/// -4.9 dB at +0.5, repeats within 0.2 dB.
#[test]
fn the_swat_position_moves_the_mel_level_difference_monotonically() {
    let spec = TaskId::Swatting.spec();
    let extractor = Extractor::new(&Preset::paper(), &spec, 44_100);
    let mut backend = events_only_backend();
    let mut levels = Vec::new();
    for k in 0..6 {
        let base = -0.5 + 0.2 * f64::from(k);
        let repeats: Vec<f64> = (0..2)
            .map(|seed| {
                let episode = run(&mut backend, &spec, &[base, 1.4, 3.2], 30 + seed);
                let first = first_strike(&spec, &episode).expect("every swat strikes");
                extractor
                    .level_difference_db(audio(&episode), first.onset, 0.05)
                    .unwrap()
            })
            .collect();
        println!("base {base:+.1}: left - right {repeats:.2?} dB");
        levels.push(repeats);
    }
    let spread = levels
        .iter()
        .map(|r| (r[0] - r[1]).abs())
        .fold(0.0, f64::max);
    let means: Vec<f64> = levels.iter().map(|r| mean(r)).collect();
    for pair in means.windows(2) {
        assert!(
            pair[0] - pair[1] > 3.0 * spread.max(0.05),
            "the level difference must fall by several repeat spreads ({spread:.2} dB): {means:.2?}"
        );
    }
    assert!(means[0] - means[5] > 6.0, "{means:.2?}");
}

/// Striking horizontally, over a sweep of the shoulder's speed (the other dimensions at the
/// middle of the space), two repeats each: where the ball first lands on the box top moves, and
/// the two microphones' mel level difference falls as the landing's distance difference to
/// them grows, over more than 3 dB and several times what landings at one place differ. (A
/// repeat may land elsewhere than its twin: each landing is its own point.) Seen here: 4.2 dB
/// over 0.23 m, landings at one place within 0.4 dB.
#[test]
fn the_ball_s_landing_place_moves_the_box_s_level_difference_monotonically() {
    let spec = TaskId::StrikingHorizontal.spec();
    let extractor = Extractor::new(&Preset::paper(), &spec, 44_100);
    let mut backend = events_only_backend();
    let space = &spec.action_space;
    let shoulder = spec.action_index("shoulder_vel").unwrap();
    let mut points = Vec::new();
    for k in 0..7 {
        let mut action = space.center();
        action[shoulder] =
            space.low[shoulder] + (space.high[shoulder] - space.low[shoulder]) * f64::from(k) / 6.0;
        for seed in 0..2 {
            let episode = run(&mut backend, &spec, &action, 50 + seed);
            let first = first_strike(&spec, &episode).expect("every swing of the sweep strikes");
            let place = backend
                .microphone_distance_difference(&spec, &first.position)
                .unwrap();
            let level = extractor
                .level_difference_db(audio(&episode), first.onset, 0.05)
                .unwrap();
            println!(
                "shoulder {:+.2}, seed {seed}: distance difference {place:+.3} m, level difference {level:+.2} dB",
                action[shoulder]
            );
            points.push((place, level));
        }
    }
    let (mut spread, mut range) = (0.0f64, 0.0f64);
    for a in &points {
        for b in &points {
            range = range.max(a.1 - b.1);
            if (b.0 - a.0).abs() <= 0.01 {
                spread = spread.max((a.1 - b.1).abs());
            } else if b.0 > a.0 + 0.02 {
                assert!(
                    b.1 < a.1,
                    "farther from the first microphone must be quieter there: {a:.3?} then {b:.3?}"
                );
            }
        }
    }
    assert!(
        range > 3.0 && range > 3.0 * spread,
        "range {range:.2} dB, landings at one place within {spread:.2} dB"
    );
}
