//! BatchNorm statistics for the inputs a frozen encoder will see. BYOL pretrains on crops
//! resized to (bands / 4, frames / 8); the probe reads whole clips. Each convolution of the
//! encoder sees mostly zero padding on a 4 x 14 crop and real values on a 16 x 113 clip, so
//! its outputs' variance on whole clips is several times the stored running variance, and the
//! mismatch compounds over the encoder's sixteen convolutions: measured on a width-0.125
//! encoder pretrained by aurl, whole clips came out of the encoder about 1 000 times larger in
//! inference mode than in training mode, and a linear probe on them did worse than Random.
//! (The reference code's probe hides this by leaving BatchNorm in training mode, so that the
//! statistics drift towards the probe's inputs while it trains.)
//!
//! So before the latents are computed, every running mean and variance is recomputed over the
//! train split's clips with the weights frozen ("precise BatchNorm"): batch `k` is averaged in
//! with momentum `1 / (k + 1)`, which makes each statistic the mean of the batches'. The test
//! split is never seen. The same is done for a randomly initialised encoder, whose running
//! statistics (0 and 1) describe no input at all.

use super::views::{Pool, PoolError, ViewConfig, view};
use crate::features::ChannelStats;
use aurl_models::ResNetish18;
use burn::module::Module;
use burn::tensor::Device;

/// `encoder` with its running statistics recomputed over the pool's clips `indices` (whole,
/// normalised by `stats`) in batches of `batch`, weights unchanged; in inference mode.
pub fn recalibrate(
    encoder: ResNetish18,
    pool: &Pool,
    indices: &[usize],
    stats: &ChannelStats,
    batch: usize,
    device: &Device,
) -> Result<ResNetish18, PoolError> {
    // Without autodiff (nothing here is differentiated), in training mode (so that each
    // forward pass updates the running statistics).
    let device = device.clone().without_autodiff();
    let mut encoder = encoder.valid().train();
    let momenta: Vec<f64> = encoder
        .batch_norms_mut()
        .iter()
        .map(|b| b.momentum)
        .collect();
    let views = ViewConfig::whole(stats);
    // Batches of one have no variance: the last is folded into the one before.
    let size = batch.max(2);
    let mut chunks: Vec<Vec<usize>> = indices.chunks(size).map(<[usize]>::to_vec).collect();
    if chunks.len() > 1 && chunks.last().is_some_and(|c| c.len() < 2) {
        let last = chunks.pop().expect("more than one");
        chunks.last_mut().expect("more than one").extend(last);
    }
    for (k, chunk) in chunks.iter().enumerate() {
        for bn in encoder.batch_norms_mut() {
            bn.momentum = 1.0 / (k as f64 + 1.0);
        }
        let pairs: Vec<(usize, usize)> = chunk.iter().map(|&i| (i, i)).collect();
        let x = view(pool, &pairs, 0, &views, &device)?;
        let _ = encoder.features(x);
    }
    for (bn, m) in encoder.batch_norms_mut().into_iter().zip(momenta) {
        bn.momentum = m;
    }
    Ok(encoder.valid())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::FeatureCache;
    use crate::features::stats::clip_moments;
    use aurl_models::EncoderConfig;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn values(t: burn::tensor::Tensor<2>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    /// With the whole set in one batch, the recalibrated encoder in inference mode computes
    /// exactly what training mode computes on that batch (its statistics are the batch's);
    /// before, with the statistics of initialisation, it does not.
    #[test]
    fn recalibrated_statistics_are_the_inputs_own() {
        let (n, per) = (12, 2 * 16 * 40);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let features: Vec<f32> = (0..n * per).map(|_| rng.random_range(0.0..3.0)).collect();
        let moments = features.chunks(per).map(|c| clip_moments(c, 2)).collect();
        let cache = FeatureCache {
            preset: crate::features::Preset::paper(),
            shape: [n, 2, 16, 40],
            episodes: (0..n).collect(),
            features,
            moments,
        };
        let pool = Pool::new(vec![&cache]).unwrap();
        let stats = pool.stats();
        let device = Device::flex();
        // Drawn under the host generator's lock, as every draw of this crate's tests is, so
        // that no test draws into another's seeded stream.
        let encoder = aurl_models::seeded(&device, 3, |host| {
            EncoderConfig {
                in_channels: 2,
                width: 0.0625,
            }
            .init(host)
        });
        let all: Vec<usize> = (0..n).collect();
        let pairs: Vec<(usize, usize)> = all.iter().map(|&i| (i, i)).collect();
        let config = ViewConfig::whole(&stats);
        let x = view(&pool, &pairs, 0, &config, &device).unwrap();
        let training = values(encoder.clone().train().features(x.clone()));
        let stale = values(encoder.valid().features(x.clone()));
        let fresh = recalibrate(encoder, &pool, &all, &stats, n, &device).unwrap();
        let inference = values(fresh.features(x));
        let worst = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max)
        };
        let scale = training.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
        // burn's running variance is the unbiased one, the batch's normalisation the biased
        // one: they differ by n / (n - 1) per layer, so agreement is to a few per cent.
        assert!(
            worst(&training, &inference) < 0.05 * scale,
            "{}",
            worst(&training, &inference)
        );
        assert!(
            worst(&training, &stale) > 0.2 * scale,
            "{}",
            worst(&training, &stale)
        );
    }
}
