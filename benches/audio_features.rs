//! The audio baseline's features: data2vec-audio-base on 4 s clips at 16 kHz (64 000 samples),
//! inference, the mean-pooled last hidden state, one clip and a pass of four (the baseline's).
//! The weights' values do not change the cost; they are burn's seeded initialisation.
//!
//!     cargo bench --profile dev --bench audio_features
//!     python3 benches/audio_features_reference.py     # transformers, the same shapes
//!
//! The figures, as clips a second against transformers', are in BENCHMARKS.md.

use aurl_models::Data2VecAudioConfig;
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn audio_features(c: &mut Criterion) {
    let device = Device::flex();
    let model =
        aurl_models::seeded(&device, 0, |host| Data2VecAudioConfig::default().init(host)).valid();
    let clip: Vec<f32> = (0..64_000).map(|i| (i as f32 * 0.013).sin()).collect();
    let mut group = c.benchmark_group("audio_features");
    group.sample_size(10);
    for clips in [1, 4] {
        let data: Vec<f32> = (0..clips).flat_map(|_| clip.iter().copied()).collect();
        let x = Tensor::<2>::from_data(TensorData::new(data, [clips, 64_000]), &device);
        group.bench_function(format!("{clips} clips of 4 s"), |b| {
            b.iter(|| black_box(model.pooled(x.clone()).into_data()))
        });
    }
    group.finish();
}

criterion_group!(benches, audio_features);
criterion_main!(benches);
