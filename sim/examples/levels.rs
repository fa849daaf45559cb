//! Levels of the synthesized sound over random actions, per task: the analog peak at the
//! converter (dB re full scale, before clipping) and the `full_scale_velocity_m_s` that would
//! leave 6 dB of headroom above the loudest episode. The tool for setting a task's gain (the
//! `[sensor]` of its sound file), as one sets a preamp's gain on the robot.
//!
//!     cargo run --release -p aurl-sim --example levels -- [EPISODES_PER_TASK]

use aurl_gym::{RobotBackend, SAMPLE_RATE, TaskId, trajectory};
use aurl_sim::{SimBackend, SimConfig, scene};
use aurl_sound::{SoundModel, SoundParams};
use rand::SeedableRng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let episodes: usize = std::env::args().nth(1).map_or(Ok(30), |a| a.parse())?;
    // The physics alone: the example synthesizes each episode's sound itself, stopping before
    // the converter, to see the level a gain would have to take.
    let mut backend = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        sound: false,
        ..SimConfig::default()
    });
    for task in TaskId::ALL {
        let spec = task.spec();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(77);
        let mut peaks: Vec<(f64, Vec<f64>, usize)> = Vec::new();
        let mut sound: Option<SoundModel> = None;
        for k in 0..episodes {
            let action = spec.sample_action(&mut rng);
            backend.reset(&spec, k as u64)?;
            let episode = backend.execute(&trajectory(&spec, &action)?)?;
            let sound = match &sound {
                Some(s) => s,
                None => sound.insert(SoundModel::new(
                    &scene::sound_scene(backend.model().expect("reset loads the scene")),
                    SoundParams::load(&backend.config().assets, task)?,
                    f64::from(SAMPLE_RATE),
                )?),
            };
            let samples = (spec.clip_seconds * f64::from(SAMPLE_RATE)).round() as usize;
            // The surface velocity through the sensor's linear part: the analog level at the
            // converter, before the noise floor, quantisation and clipping.
            let mut velocity = sound.mic_velocity(
                episode.contacts.as_ref().expect("simulated"),
                &episode.joints,
                samples,
                &mut rand_chacha::ChaCha8Rng::seed_from_u64(k as u64),
            )?;
            let mut peak = 0.0f32;
            for analog in &mut velocity {
                sound.sensor_chain()?.apply(analog);
                peak = analog.iter().fold(peak, |m, x| m.max(x.abs()));
            }
            peaks.push((20.0 * f64::from(peak).max(1e-12).log10(), action, k));
        }
        peaks.sort_by(|a, b| a.0.total_cmp(&b.0));
        let full_scale = sound
            .expect("at least one episode")
            .params()
            .sensor
            .full_scale_velocity_m_s;
        let (loudest, action, seed) = &peaks[peaks.len() - 1];
        println!(
            "{:<20} peaks dBFS: min {:6.1}  median {:6.1}  max {:6.1}   full_scale_velocity_m_s {full_scale} -> {:.3} for 6 dB headroom; the loudest: action {action:.3?}, seed {seed}",
            spec.name,
            peaks[0].0,
            peaks[peaks.len() / 2].0,
            loudest,
            full_scale * 10f64.powf((loudest + 6.0) / 20.0)
        );
    }
    Ok(())
}
