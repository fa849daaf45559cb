//! The video baseline's features: torchvision's ResNet-18 at full width on 224 x 224 frames,
//! inference, one episode's five frames and a batch of eight episodes (40 frames). The
//! weights' values do not change the cost; they are burn's seeded initialisation.
//!
//!     cargo bench --profile dev --bench video_features
//!     python3 benches/video_features_reference.py     # torchvision, the same shapes
//!
//! The figures, as frames a second against torchvision's, are in BENCHMARKS.md.

use aurl_models::ResNet18Config;
use aurl_models::resnet18::normalised_images;
use burn::module::Module;
use burn::tensor::Device;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn video_features(c: &mut Criterion) {
    let device = Device::flex();
    let net = aurl_models::seeded(&device, 0, |host| ResNet18Config::default().init(host)).valid();
    let frame: Vec<u8> = (0..224 * 224 * 3).map(|i| (i * 37 % 251) as u8).collect();
    let mut group = c.benchmark_group("video_features");
    group.sample_size(10);
    for frames in [5, 40] {
        let views: Vec<&[u8]> = (0..frames).map(|_| frame.as_slice()).collect();
        group.bench_function(format!("{frames} frames of 224x224"), |b| {
            b.iter(|| {
                let x = normalised_images(&views, 224, 224, &device).unwrap();
                black_box(net.features(x).into_data())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, video_features);
criterion_main!(benches);
