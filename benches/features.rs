//! Features of one simulated swatting clip (2 microphones, 4 s at 44.1 kHz), per preset: the
//! whole extraction (clip, resample, mel) and its two parts, on one core.
//!
//!     cargo bench --bench features
//!
//! The whole-dataset figures against torchaudio and librosa are in BENCHMARKS.md
//! (`aurl features` and `benches/features_reference.py`).

use aurl_gym::{Audio, RobotBackend, TaskId, trajectory};
use aurl_learn::features::{Extractor, MelSpectrogram, Preset, resample};
use aurl_sim::{SimBackend, SimConfig};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn clip() -> Audio {
    let spec = TaskId::Swatting.spec();
    let mut backend = SimBackend::new(SimConfig::default());
    backend.reset(&spec, 1).unwrap();
    let action = spec.action_space.center();
    let episode = backend
        .execute(&trajectory(&spec, &action).unwrap())
        .unwrap();
    episode.audio.unwrap()
}

fn features(c: &mut Criterion) {
    let audio = clip();
    let spec = TaskId::Swatting.spec();
    let mut group = c.benchmark_group("features");
    group.sample_size(30);
    for preset in [Preset::paper(), Preset::reference_code()] {
        let extractor = Extractor::new(&preset, &spec, audio.sample_rate);
        eprintln!("{}: shape {:?}", preset.name, extractor.shape());
        group.bench_function(format!("{}/extract", preset.name), |b| {
            b.iter(|| black_box(extractor.extract(&audio).unwrap()))
        });
        let n = preset.clip_samples(&spec, audio.sample_rate);
        let clipped: Vec<Vec<f32>> = audio
            .channels
            .iter()
            .map(|c| c[..n.min(c.len())].to_vec())
            .collect();
        group.bench_function(format!("{}/resample", preset.name), |b| {
            b.iter(|| black_box(resample(&clipped, audio.sample_rate, preset.rate).unwrap()))
        });
        let resampled = resample(&clipped, audio.sample_rate, preset.rate).unwrap();
        let mel = MelSpectrogram::new(preset.stft, &preset.mel, preset.rate, preset.log_floor);
        group.bench_function(format!("{}/mel", preset.name), |b| {
            b.iter(|| {
                for c in &resampled {
                    black_box(mel.compute(c).unwrap());
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, features);
criterion_main!(benches);
