//! What random actions of the simulation do that a learner could hear: per task, over random
//! actions with fixed seeds, how often an episode ends in a protective stop, keeps striking
//! after the arm has stopped, or stays silent; how impacts compare with the momentum they can
//! exchange; how often rattle beads strike together; when the rattle's first strike comes;
//! where the swatting strike lands against the microphones' level difference in the paper's
//! mel features; and the paper's normalised distance of random pairs.
//!
//!     cargo run --release --example fidelity -- [ACTIONS] [TASK...]
//!
//! With `AURL_ASSETS=DIR` it reads a copy of `assets/ur10_urdf/` instead of the embedded one,
//! for trying a change of a work cell or a tool before rebuilding.
//!
//! Every figure of the fidelity issue's closing note and the README's strike table comes from
//! this example.

use aurl_gym::Assets;
use aurl_gym::LATE_STRIKE_S as LATE_AFTER_END_S;
use aurl_gym::{Episode, Impact, RobotBackend, TaskId, TaskSpec, trajectory};
use aurl_learn::features::{Extractor, Preset};
use aurl_learn::similarity::{RepeatStats, audio_distance};
use aurl_sim::{SimBackend, SimConfig};
use aurl_sound::StrikeBodies;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn run(backend: &mut SimBackend, spec: &TaskSpec, action: &[f64], seed: u64) -> Episode {
    backend.reset(spec, seed).expect("reset");
    backend
        .execute(&trajectory(spec, action).expect("a valid action"))
        .expect("execute")
}

fn strikes(spec: &TaskSpec, e: &Episode) -> Vec<Impact> {
    let strikes = StrikeBodies::of(&Assets::Embedded, spec.id).expect("the sound files parse");
    e.contacts
        .as_ref()
        .expect("simulated")
        .strikes(|b| strikes.contains(b))
        .copied()
        .collect()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let actions: usize = args.next().map_or(100, |a| a.parse().expect("ACTIONS"));
    let tasks: Vec<TaskId> = {
        let named: Vec<TaskId> = args.map(|t| t.parse().expect("a task")).collect();
        if named.is_empty() {
            TaskId::ALL.to_vec()
        } else {
            named
        }
    };
    let assets =
        std::env::var_os("AURL_ASSETS").map_or(Assets::Embedded, |d| Assets::Dir(d.into()));
    let mut backend = SimBackend::new(SimConfig {
        assets,
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    for task in tasks {
        let spec = task.spec();
        let mut rng = ChaCha8Rng::seed_from_u64(2000 + task as u64);
        let (mut stops, mut silent, mut late, mut many) = (0, 0, 0, 0);
        let mut ratios = Vec::new();
        let mut speeds = Vec::new();
        let mut first = Vec::new();
        let (mut together, mut bead_strikes) = (0usize, 0usize);
        let mut place_level = Vec::new();
        let extractor = Extractor::new(&Preset::paper(), &spec, 44_100);
        for k in 0..actions {
            let action = spec.sample_action(&mut rng);
            let e = run(&mut backend, &spec, &action, 10_000 + k as u64);
            let s = strikes(&spec, &e);
            stops += usize::from(e.timing.fault.is_some());
            silent += usize::from(s.is_empty());
            many += usize::from(s.len() > 100);
            late += usize::from(
                s.iter()
                    .any(|i| i.onset > e.timing.program_end + LATE_AFTER_END_S),
            );
            for i in &s {
                // The most momentum an impact of approach speed v can exchange is
                // (1 + e) m* v <= 2 m* v, m* the mass it met.
                if i.effective_mass.is_finite() && i.approach_speed > 0.0 {
                    ratios.push(i.impulse / (2.0 * i.effective_mass * i.approach_speed));
                }
                speeds.push(i.approach_speed);
            }
            if let Some(i) = s.first() {
                first.push(i.onset - e.timing.program_start);
            }
            if task == TaskId::Rattling {
                bead_strikes += s.len();
                together += s
                    .iter()
                    .enumerate()
                    .filter(|(a, i)| {
                        s.iter().enumerate().any(|(b, j)| {
                            *a != b && (i.onset - j.onset).abs() < 2e-4 && {
                                let d: f64 = (0..3)
                                    .map(|k| (i.position[k] - j.position[k]).powi(2))
                                    .sum();
                                d.sqrt() < 1e-3
                            }
                        })
                    })
                    .count();
            }
            if let (Some(i), Some(audio)) = (s.first(), e.audio.as_ref())
                && spec.channels() == 2
            {
                place_level.push((
                    backend
                        .microphone_distance_difference(&spec, &i.position)
                        .expect("two microphones"),
                    level_difference(&extractor, audio, i.onset),
                ));
            }
        }
        let n = actions as f64;
        println!("## {}", spec.name);
        println!(
            "protective stops {stops}/{actions} ({:.1} %), silent {silent}/{actions} ({:.1} %), striking > {LATE_AFTER_END_S} s after the end {late}/{actions} ({:.1} %), > 100 strikes {many}/{actions}",
            100.0 * stops as f64 / n,
            100.0 * silent as f64 / n,
            100.0 * late as f64 / n
        );
        ratios.sort_by(f64::total_cmp);
        speeds.sort_by(f64::total_cmp);
        println!(
            "strikes {}: impulse / (2 m* v) p50 {:.2} p90 {:.2} max {:.2}, {} above 1; approach speed p10 {:.2} p50 {:.2} p90 {:.2} m/s",
            speeds.len(),
            percentile(&ratios, 0.5),
            percentile(&ratios, 0.9),
            ratios.last().copied().unwrap_or(f64::NAN),
            ratios.iter().filter(|&&r| r > 1.0).count(),
            percentile(&speeds, 0.1),
            percentile(&speeds, 0.5),
            percentile(&speeds, 0.9)
        );
        first.sort_by(f64::total_cmp);
        println!(
            "first strike after the program starts: p10 {:.3} p50 {:.3} p90 {:.3} s",
            percentile(&first, 0.1),
            percentile(&first, 0.5),
            percentile(&first, 0.9)
        );
        if task == TaskId::Rattling {
            println!("bead strikes within 0.2 ms and 1 mm of another: {together}/{bead_strikes}");
        }
        if !place_level.is_empty() {
            let (dr, dbs): (Vec<f64>, Vec<f64>) = place_level.iter().copied().unzip();
            let mut sorted = dbs.clone();
            sorted.sort_by(f64::total_cmp);
            println!(
                "first strike's distance difference to the microphones vs their mel level difference: p10 {:.1} p90 {:.1} dB, Spearman {:.2} over {} strikes",
                percentile(&sorted, 0.1),
                percentile(&sorted, 0.9),
                spearman(&dr, &dbs),
                dbs.len()
            );
        }
        // The paper's normalised distance of random pairs: 10 actions x 5 repeats.
        let mut rng = ChaCha8Rng::seed_from_u64(3000 + task as u64);
        let episodes: Vec<Vec<Episode>> = (0..10)
            .map(|_| {
                let action = spec.sample_action(&mut rng);
                (0..5)
                    .map(|r| run(&mut backend, &spec, &action, 20_000 + r))
                    .collect()
            })
            .collect();
        if spec.channels() == 2 {
            let spreads: Vec<f64> = episodes
                .iter()
                .filter_map(|repeats| {
                    let dbs: Vec<f64> = repeats
                        .iter()
                        .filter_map(|e| {
                            let first = strikes(&spec, e).first().copied()?;
                            let audio = e.audio.as_ref()?;
                            Some(level_difference(&extractor, audio, first.onset))
                        })
                        .collect();
                    (dbs.len() > 1).then(|| std_dev(&dbs))
                })
                .collect();
            println!(
                "the level difference's standard deviation over 5 repeats: mean {:.2} dB over {} actions",
                spreads.iter().sum::<f64>() / spreads.len().max(1) as f64,
                spreads.len()
            );
        }
        if task == TaskId::Swatting {
            base_sweep(&mut backend, &spec, &extractor);
            shoulder_sweep(&mut backend, &spec);
        }
        if matches!(task, TaskId::StrikingHorizontal | TaskId::StrikingVertical) {
            place_sweeps(&mut backend, &spec, &extractor);
        }
        let clips: Vec<Vec<&aurl_gym::Audio>> = episodes
            .iter()
            .map(|r| r.iter().map(|e| e.audio.as_ref().expect("sound")).collect())
            .collect();
        let repeats = RepeatStats::of(&clips, &spec).expect("repeats that differ");
        let mut random = Vec::new();
        for i in 0..10 {
            for j in i + 1..10 {
                let d = audio_distance(clips[i][0], clips[j][1], &spec).expect("distance");
                random.push(repeats.normalise(d));
            }
        }
        println!(
            "normalised distance of random pairs (10 actions x 5 repeats): {:.2}\n",
            random.iter().sum::<f64>() / random.len() as f64
        );
    }
}

fn std_dev(values: &[f64]) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt()
}

/// The first microphone's level over the second's in the paper's mel features over the 50 ms
/// after `onset`, dB.
fn level_difference(extractor: &Extractor, audio: &aurl_gym::Audio, onset: f64) -> f64 {
    extractor
        .level_difference_db(audio, onset, 0.05)
        .expect("a two-microphone clip")
}

/// Swatting over a sweep of base speeds (shoulder 1.4 rad/s, acceleration 3.2 rad/s^2), 5 repeats
/// each: where the first strike lands and the microphones' level difference there.
fn base_sweep(backend: &mut SimBackend, spec: &TaskSpec, extractor: &Extractor) {
    println!(
        "base speed sweep: base rad/s, strike y m, level difference dB (mean, sd of 5 repeats)"
    );
    for k in 0..=10 {
        let base = -0.5 + 0.1 * k as f64;
        let (mut ys, mut dbs) = (Vec::new(), Vec::new());
        for r in 0..5 {
            let e = run(backend, spec, &[base, 1.4, 3.2], 30_000 + r);
            if let (Some(i), Some(audio)) = (strikes(spec, &e).first(), e.audio.as_ref()) {
                ys.push(i.position[1]);
                dbs.push(level_difference(extractor, audio, i.onset));
            }
        }
        if ys.is_empty() {
            println!("  {base:5.2}  no strike");
            continue;
        }
        println!(
            "  {base:5.2}  {:6.3}  {:6.2} {:5.2}",
            ys.iter().sum::<f64>() / ys.len() as f64,
            dbs.iter().sum::<f64>() / dbs.len() as f64,
            std_dev(&dbs)
        );
    }
}

/// Swatting over a sweep of shoulder speeds (base 0, acceleration 3.5 rad/s^2), 3 repeats each:
/// the first strike's approach speed, and the shoulder's speed when it came against the speed
/// it had reached (below it: the blade met the board during the stop's deceleration).
fn shoulder_sweep(backend: &mut SimBackend, spec: &TaskSpec) {
    println!(
        "shoulder speed sweep: shoulder rad/s, first strike's approach speed m/s (mean, sd of 3), shoulder speed then rad/s"
    );
    for k in 0..=8 {
        let shoulder = 1.2 + 0.05 * k as f64;
        let (mut speeds, mut at) = (Vec::new(), Vec::new());
        for r in 0..3 {
            let e = run(backend, spec, &[0.0, shoulder, 3.5], 40_000 + r);
            if let Some(i) = strikes(spec, &e).first() {
                speeds.push(i.approach_speed);
                if let Some(sample) = e.joints.samples.iter().find(|s| s.t >= i.onset) {
                    at.push(sample.qd[1]);
                }
            }
        }
        if speeds.is_empty() {
            println!("  {shoulder:4.2}  no strike");
            continue;
        }
        println!(
            "  {shoulder:4.2}  {:5.2} {:5.2}  {:5.2}",
            speeds.iter().sum::<f64>() / speeds.len() as f64,
            std_dev(&speeds),
            at.iter().sum::<f64>() / at.len().max(1) as f64
        );
    }
}

/// The striking tasks, each continuous action dimension swept over 7 values with the others at
/// the middle of the space, 3 repeats each: how far the first strike's place moves (its
/// distance difference to the microphones), how the level difference follows it (Spearman over
/// the 7 means), and the smallest step between neighbouring means against the largest spread
/// of one value's repeats.
fn place_sweeps(backend: &mut SimBackend, spec: &TaskSpec, extractor: &Extractor) {
    println!(
        "place sweeps: dimension, distance difference range m, level difference range dB, Spearman, smallest step / largest repeat spread dB"
    );
    let space = &spec.action_space;
    for d in (0..space.dim()).filter(|&d| !space.integer[d]) {
        let (mut places, mut levels, mut spread) = (Vec::new(), Vec::new(), 0.0f64);
        for k in 0..7 {
            let mut action = space.center();
            action[d] = space.low[d] + (space.high[d] - space.low[d]) * k as f64 / 6.0;
            let (mut dr, mut db) = (Vec::new(), Vec::new());
            for r in 0..3 {
                let e = run(backend, spec, &action, 50_000 + r);
                if let (Some(i), Some(audio)) = (strikes(spec, &e).first(), e.audio.as_ref()) {
                    dr.push(
                        backend
                            .microphone_distance_difference(spec, &i.position)
                            .expect("two microphones"),
                    );
                    db.push(level_difference(extractor, audio, i.onset));
                }
            }
            if db.len() == 3 {
                places.push(dr.iter().sum::<f64>() / 3.0);
                levels.push(db.iter().sum::<f64>() / 3.0);
                spread = spread.max(
                    db.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v))
                        - db.iter().fold(f64::INFINITY, |m, &v| m.min(v)),
                );
            }
        }
        if places.len() < 3 {
            println!("  {}: fewer than 3 values strike", space.names[d]);
            continue;
        }
        let range = |v: &[f64]| {
            v.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x))
                - v.iter().fold(f64::INFINITY, |m, &x| m.min(x))
        };
        let mut order: Vec<usize> = (0..places.len()).collect();
        order.sort_by(|&a, &b| places[a].total_cmp(&places[b]));
        let step = order
            .windows(2)
            .map(|w| (levels[w[1]] - levels[w[0]]).abs())
            .fold(f64::INFINITY, f64::min);
        println!(
            "  {:<14} {:5.3}  {:5.2}  {:5.2}  {:5.2} / {:4.2}",
            space.names[d],
            range(&places),
            range(&levels),
            spearman(&places, &levels),
            step,
            spread
        );
    }
}

fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let rank = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
        let mut r = vec![0.0; v.len()];
        for (k, &i) in idx.iter().enumerate() {
            r[i] = k as f64;
        }
        r
    };
    let (rx, ry) = (rank(x), rank(y));
    let n = x.len() as f64;
    let mx = rx.iter().sum::<f64>() / n;
    let my = ry.iter().sum::<f64>() / n;
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}
