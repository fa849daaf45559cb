//! Where a collected episode's time goes, per task, part by part: the reset's settling, MuJoCo's
//! step (collision, constraint solver, the rest: smooth dynamics, actuation and integration),
//! the contact recorder with the controller, the sound model (the modal synthesis of the
//! microphones' velocity, then the sensor chain and the 16-bit conversion) and the collector's
//! own work on the result (the WAV's encoding, its checksum, its write and the row's, each
//! through a temporary file, renamed, as the collector writes them: unsynced, with the
//! filesystem synced once a second in the background).
//!
//! Each episode runs as `aurl collect` runs it: random actions from one seed, the episode's
//! seed from the collection's, early stop once everything is still. MuJoCo's timers
//! (`mjcb_time`) split its step; they cost a little themselves, so MuJoCo's share here is a
//! little above what it is without them. The contact recorder and the controller are what
//! `execute` spends beyond MuJoCo's steps and the sound; `step_profile` (aurl-sim's example)
//! takes the recorder's own share apart by replaying an episode with and without it.
//!
//!     cargo run --release --example episode_profile -- [EPISODES] [DIR] [TASK...]
//!
//! `DIR` is where the collector's writes are timed (a temporary directory of it; default the
//! system's temporary directory): give the disk a collection writes to.

use aurl_gym::{RobotBackend, SAMPLE_RATE, TaskId, WavFormat, encode_wav, trajectory};
use aurl_learn::data::collect::{draw_actions, episode_seed};
use aurl_learn::data::dataset::durable::{collection_durability, write_durably};
use aurl_learn::data::dataset::sha256_hex;
use aurl_sim::{SimBackend, SimConfig};
use mujoco_rs::mujoco_c::{mjcb_time, mjtTimer};
use mujoco_rs::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::time::Instant;

static START: OnceLock<Instant> = OnceLock::new();

extern "C" fn now() -> f64 {
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// Milliseconds since `start`.
fn ms(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// MuJoCo's step count and the milliseconds its timers give the step and its parts, summed.
#[derive(Clone, Copy, Debug, Default)]
struct Steps {
    number: f64,
    step: f64,
    collision: f64,
    solver: f64,
}

impl Steps {
    fn read<M: mujoco_rs::wrappers::mj_model::traits::ModelType>(data: &MjData<M>) -> Self {
        let t = data.timer();
        let get = |k: mjtTimer| t[k as usize].duration * 1e3;
        Self {
            number: t[mjtTimer::mjTIMER_STEP as usize].number as f64,
            step: get(mjtTimer::mjTIMER_STEP),
            collision: get(mjtTimer::mjTIMER_POS_COLLISION),
            solver: get(mjtTimer::mjTIMER_CONSTRAINT),
        }
    }

    /// `self` and `other` field by field, combined by `f`.
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self {
            number: f(self.number, other.number),
            step: f(self.step, other.step),
            collision: f(self.collision, other.collision),
            solver: f(self.solver, other.solver),
        }
    }
}

/// The parts of one task's episodes, milliseconds summed over them.
#[derive(Debug, Default)]
struct Parts {
    episodes: usize,
    settle: Steps,
    settle_other: f64,
    run: Steps,
    execute_other: f64,
    synthesis: f64,
    sensor: f64,
    encode: f64,
    checksum: f64,
    write_wav: f64,
    write_row: f64,
    contacts: usize,
}

fn main() {
    let mut args = std::env::args().skip(1);
    let episodes: usize = args.next().map_or(20, |a| a.parse().expect("EPISODES"));
    let dir: PathBuf = args.next().map_or_else(std::env::temp_dir, PathBuf::from);
    let tasks: Vec<TaskId> = {
        let named: Vec<TaskId> = args.map(|a| a.parse().expect("a task name")).collect();
        if named.is_empty() {
            TaskId::ALL.to_vec()
        } else {
            named
        }
    };
    let scratch = dir.join(format!(".aurl-episode-profile-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("the write directory");
    START.get_or_init(Instant::now);
    // As the collector writes: unsynced, a background thread syncing the filesystem
    // (`aurl_learn::data::dataset::durable`), or each file synced where that is not possible.
    let durability = collection_durability();
    let flusher = aurl_learn::data::dataset::Flusher::start(&scratch);
    // SAFETY: this program runs MuJoCo on this thread only.
    unsafe { mjcb_time = Some(now) };

    println!("{episodes} episodes a task, milliseconds an episode (mean)\n");
    println!(
        "| task | settle steps | settling: step | collision | solver | the rest | other | episode steps | contacts a step | episode: step | collision | solver | the rest | recorder, controller | synthesis | sensor, 16-bit | WAV encode | SHA-256 | WAV write | row write | total |"
    );
    println!("|{}", "---|".repeat(21));
    for task in tasks {
        let spec = task.spec();
        let mut backend = SimBackend::new(SimConfig::default());
        let actions = draw_actions(&spec, episodes, 0).expect("actions");
        let mut parts = Parts::default();
        for (i, action) in actions.iter().enumerate() {
            let seed = episode_seed(0, i);
            let t = trajectory(&spec, action).expect("a valid action");
            let start = Instant::now();
            backend.reset(&spec, seed).expect("reset");
            let reset_ms = ms(start);
            let settled = Steps::read(backend.data().expect("reset"));
            let start = Instant::now();
            let episode = backend.execute(&t).expect("episode");
            let execute_ms = ms(start);
            let run = Steps::read(backend.data().expect("reset")).zip(settled, |a, b| a - b);

            let sound = backend.sound().expect("sound on");
            let contacts = episode.contacts.as_ref().expect("contacts");
            let samples = (spec.clip_seconds * f64::from(SAMPLE_RATE)).round() as usize;
            let start = Instant::now();
            let velocity = sound
                .mic_velocity(
                    contacts,
                    &episode.joints,
                    samples,
                    &mut ChaCha8Rng::seed_from_u64(seed),
                )
                .expect("synthesis");
            let synthesis_ms = ms(start);
            std::hint::black_box(velocity);
            let start = Instant::now();
            std::hint::black_box(
                sound
                    .render(contacts, &episode.joints, samples, seed)
                    .expect("render"),
            );
            let render_ms = ms(start);

            let audio = episode.audio.as_ref().expect("audio");
            let start = Instant::now();
            let bytes = encode_wav(audio, WavFormat::Pcm16).expect("encode");
            let encode_ms = ms(start);
            let start = Instant::now();
            let sum = sha256_hex(&bytes);
            let checksum_ms = ms(start);
            let start = Instant::now();
            write_durably(&scratch.join(format!("{i:06}.wav")), &bytes, durability).expect("write");
            let write_wav_ms = ms(start);
            let row = serde_json::json!({"episode": i, "sha256": sum, "action": action});
            let start = Instant::now();
            write_durably(
                &scratch.join(format!("{i:06}.json")),
                row.to_string().as_bytes(),
                durability,
            )
            .expect("write");
            let write_row_ms = ms(start);

            parts.episodes += 1;
            parts.settle = parts.settle.zip(settled, |a, b| a + b);
            parts.settle_other += reset_ms - settled.step;
            parts.run = parts.run.zip(run, |a, b| a + b);
            parts.execute_other += execute_ms - run.step - render_ms;
            parts.synthesis += synthesis_ms;
            parts.sensor += render_ms - synthesis_ms;
            parts.encode += encode_ms;
            parts.checksum += checksum_ms;
            parts.write_wav += write_wav_ms;
            parts.write_row += write_row_ms;
            parts.contacts += contacts.samples.len();
        }
        let n = parts.episodes as f64;
        let per = |v: f64| v / n;
        let rest = |s: Steps| (s.step - s.collision - s.solver) / n;
        let total =
            per(parts.settle.step + parts.settle_other + parts.run.step + parts.execute_other)
                + per(parts.synthesis + parts.sensor + parts.encode + parts.checksum)
                + per(parts.write_wav + parts.write_row);
        println!(
            "| {} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.0} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} |",
            spec.name,
            per(parts.settle.number),
            per(parts.settle.step),
            per(parts.settle.collision),
            per(parts.settle.solver),
            rest(parts.settle),
            per(parts.settle_other),
            per(parts.run.number),
            parts.contacts as f64 / parts.run.number,
            per(parts.run.step),
            per(parts.run.collision),
            per(parts.run.solver),
            rest(parts.run),
            per(parts.execute_other),
            per(parts.synthesis),
            per(parts.sensor),
            per(parts.encode),
            per(parts.checksum),
            per(parts.write_wav),
            per(parts.write_row),
            total,
        );
    }
    flusher.finish().expect("the final sync");
    let _ = std::fs::remove_dir_all(&scratch);
}
