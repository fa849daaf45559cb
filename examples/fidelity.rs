//! What random actions of the simulation do that a learner could hear: per task, over random
//! actions with fixed seeds, how often an episode ends in a protective stop, keeps striking
//! after the arm has stopped, or stays silent; how impacts compare with the momentum they can
//! exchange; how often rattle beads strike together; when the rattle's first strike comes;
//! where the swatting strike lands against the microphones' level difference in the paper's
//! mel features; and the paper's normalised distance of random pairs.
//!
//!     cargo run --release --example fidelity -- [ACTIONS] [TASK...]
//!
//! Every figure of the fidelity issue's closing note and the README's strike table comes from
//! this example.

use aurl_gym::LATE_STRIKE_S as LATE_AFTER_END_S;
use aurl_gym::{Episode, Impact, RobotBackend, TaskId, TaskSpec, trajectory};
use aurl_learn::features::{Extractor, Preset};
use aurl_learn::similarity::{audio_distance, normalised};
use aurl_sim::scene::is_sounding_body;
use aurl_sim::{SimBackend, SimConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn run(backend: &mut SimBackend, spec: &TaskSpec, action: &[f64], seed: u64) -> Episode {
    backend.reset(spec, seed).expect("reset");
    backend
        .execute(&trajectory(spec, action).expect("a valid action"))
        .expect("execute")
}

fn strikes(spec: &TaskSpec, e: &Episode) -> Vec<Impact> {
    e.contacts
        .as_ref()
        .expect("simulated")
        .strikes(|b| is_sounding_body(spec.id, b))
        .copied()
        .collect()
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// The lighter of the two bodies' masses that can move (a static body's is infinite): the
/// most momentum an impact of approach speed v can exchange is (1 + e) m* v <= 2 m v.
fn light_mass(backend: &SimBackend, e: &Episode, i: &Impact) -> f64 {
    let model = backend.model().expect("loaded");
    let contacts = e.contacts.as_ref().expect("simulated");
    let mass = |body: u16| {
        let name = &contacts.bodies[body as usize];
        let id = (0..model.nbody() as usize)
            .find(|&b| {
                model.id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, b)
                    == Some(name.as_str())
            })
            .expect("a body of the model");
        if model.body_weldid()[id] == 0 {
            f64::INFINITY
        } else {
            model.body_mass()[id]
        }
    };
    mass(i.body1).min(mass(i.body2))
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
    let mut backend = SimBackend::new(SimConfig {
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
                let m = light_mass(&backend, &e, i);
                if m.is_finite() && i.approach_speed > 0.0 {
                    ratios.push(i.impulse / (2.0 * m * i.approach_speed));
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
            if task == TaskId::Swatting
                && let (Some(i), Some(audio)) = (s.first(), e.audio.as_ref())
            {
                // The microphones' level difference in the paper's mel features, dB, averaged
                // over bands and frames of the 50 ms after the first strike.
                let f = extractor.extract(audio).expect("features");
                let [_, mels, frames] = extractor.shape();
                let preset = extractor.preset();
                let hop_s = preset.stft.hop as f64 / f64::from(preset.rate);
                let start = (i.onset / hop_s) as usize;
                let end = (start + (0.05 / hop_s).ceil() as usize).min(frames);
                let energy = |c: usize| -> f64 {
                    (0..mels)
                        .flat_map(|m| (start..end).map(move |t| (m, t)))
                        .map(|(m, t)| f64::from(f[c * mels * frames + m * frames + t]))
                        .sum()
                };
                let db = 10.0 * (energy(0).max(1e-20) / energy(1).max(1e-20)).log10();
                place_level.push((action[0], i.position[1], db));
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
            "strikes {}: impulse / (2 m v) p50 {:.2} p90 {:.2} max {:.2}, {} above 1; approach speed p10 {:.2} p50 {:.2} p90 {:.2} m/s",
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
            place_level.sort_by(|a, b| a.1.total_cmp(&b.1));
            let dbs: Vec<f64> = place_level.iter().map(|p| p.2).collect();
            let (lo, hi) = dbs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            let rho = spearman(&place_level.iter().map(|p| p.1).collect::<Vec<_>>(), &dbs);
            println!(
                "first strike's y vs left/right mel level difference: {lo:.1} .. {hi:.1} dB, Spearman {rho:.2} over {} strikes",
                dbs.len()
            );
        }
        // The paper's normalised distance of random pairs: 10 actions x 5 repeats.
        let mut rng = ChaCha8Rng::seed_from_u64(3000 + task as u64);
        let clips: Vec<Vec<aurl_gym::Audio>> = (0..10)
            .map(|_| {
                let action = spec.sample_action(&mut rng);
                (0..5)
                    .map(|r| {
                        run(&mut backend, &spec, &action, 20_000 + r)
                            .audio
                            .expect("sound")
                    })
                    .collect()
            })
            .collect();
        let mut repeats = Vec::new();
        for a in &clips {
            for r in 0..5 {
                for s in r + 1..5 {
                    repeats.push(audio_distance(&a[r], &a[s], &spec).expect("distance"));
                }
            }
        }
        let mean = repeats.iter().sum::<f64>() / repeats.len() as f64;
        let std =
            (repeats.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / repeats.len() as f64).sqrt();
        let mut random = Vec::new();
        for i in 0..10 {
            for j in i + 1..10 {
                let d = audio_distance(&clips[i][0], &clips[j][1], &spec).expect("distance");
                random.push(normalised(d, mean, std));
            }
        }
        println!(
            "normalised distance of random pairs (10 actions x 5 repeats): {:.2}\n",
            random.iter().sum::<f64>() / random.len() as f64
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
