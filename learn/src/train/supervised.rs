//! Training the encoder and a linear action head together on the train split: the
//! supervised baselines (from scratch; Sup+Aug with BYOL's crops) and the fine-tuned probe
//! (from a pretrained encoder, the reference code's default). Adam as the probe (the paper's
//! lr 1e-4, weight decay 1e-4), the loss the paper's error (squared error summed over the action's
//! dimensions, averaged over the batch). Each epoch's order is drawn from the seed and the
//! epoch; each crop from the seed, the epoch and the sample, as pretraining's.
//!
//! Also what every learned method shares at test time: the encoder's latents of whole clips
//! and a regressor's predictions, computed without autodiff with BatchNorm's running
//! statistics (inference mode).

use super::crop::CropConfig;
use super::rows;
use super::views::{Boxes, EPOCH_STREAM, Pool, PoolError, ViewConfig, view, view_rng};
use crate::features::ChannelStats;
use aurl_models::{Regressor, ResNetish18};
use burn::module::Module;
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::seq::SliceRandom;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum SupervisedError {
    #[error("{0}")]
    Pool(#[from] PoolError),
    #[error("{samples} train clips against {targets} targets")]
    Count { samples: usize, targets: usize },
    #[error(
        "a batch of {batch} from {samples} train clips: the batch must not be larger than the data"
    )]
    BatchTooLarge { batch: usize, samples: usize },
    #[error("epoch {epoch}, step {step}: the loss is {loss}; training stopped")]
    NotFinite {
        epoch: usize,
        step: usize,
        loss: f32,
    },
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RegressionConfig {
    pub lr: f64,
    pub weight_decay: f32,
    pub batch: usize,
    pub epochs: usize,
    pub seed: u64,
}

/// Clip indices of the pool as the identity pairs views take.
fn identity(indices: &[usize]) -> Vec<(usize, usize)> {
    indices.iter().map(|&i| (i, i)).collect()
}

/// Trains `model` on the pool's clips `train` (indices) against `targets` (normalised
/// actions, one row each), inputs normalised by `stats` and, with `crop`, cropped per sample.
/// Returns the model and each epoch's mean loss; `on_epoch(epoch, loss)` after each.
#[allow(clippy::too_many_arguments)]
pub fn fit(
    mut model: Regressor,
    pool: &Pool,
    train: &[usize],
    targets: &[Vec<f32>],
    stats: &ChannelStats,
    crop: Option<&CropConfig>,
    config: &RegressionConfig,
    device: &Device,
    on_epoch: &mut dyn FnMut(usize, f32),
) -> Result<(Regressor, Vec<f32>), SupervisedError> {
    if train.len() != targets.len() {
        return Err(SupervisedError::Count {
            samples: train.len(),
            targets: targets.len(),
        });
    }
    // BatchNorm needs two samples; a last batch of one is dropped.
    if config.batch > train.len() || train.len() < 2 {
        return Err(SupervisedError::BatchTooLarge {
            batch: config.batch,
            samples: train.len(),
        });
    }
    let dim = targets[0].len();
    let mut optim = AdamConfig::new()
        .with_weight_decay(Some(WeightDecayConfig::new(config.weight_decay)))
        .init();
    let mut curve = Vec::with_capacity(config.epochs);
    let mut order: Vec<usize> = (0..train.len()).collect();
    for epoch in 0..config.epochs {
        order.sort_unstable();
        order.shuffle(&mut view_rng(config.seed, epoch, EPOCH_STREAM, 0));
        let views = ViewConfig {
            stats,
            crop,
            boxes: Boxes::PerSample,
            seed: config.seed,
            epoch,
        };
        let (mut total, mut batches) = (0.0f32, 0usize);
        for (step, chunk) in order.chunks(config.batch).enumerate() {
            if chunk.len() < 2 {
                continue;
            }
            let clips: Vec<usize> = chunk.iter().map(|&k| train[k]).collect();
            let x = view(pool, &identity(&clips), 0, &views, device)?;
            let y: Vec<f32> = chunk
                .iter()
                .flat_map(|&k| targets[k].iter().copied())
                .collect();
            let y = Tensor::<2>::from_data(TensorData::new(y, [chunk.len(), dim]), device);
            let loss = (model.forward(x) - y).square().sum_dim(1).mean();
            let value = super::scalar(&loss);
            if !value.is_finite() {
                return Err(SupervisedError::NotFinite {
                    epoch,
                    step,
                    loss: value,
                });
            }
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(config.lr, model, grads);
            total += value;
            batches += 1;
        }
        let mean = total / batches.max(1) as f32;
        on_epoch(epoch, mean);
        curve.push(mean);
    }
    Ok((model, curve))
}

/// Whole clips `indices` of the pool, normalised, in batches of `batch`, through `f`.
fn map_batches(
    pool: &Pool,
    indices: &[usize],
    stats: &ChannelStats,
    batch: usize,
    device: &Device,
    f: &dyn Fn(Tensor<4>) -> Tensor<2>,
) -> Result<Vec<Vec<f32>>, PoolError> {
    let views = ViewConfig::whole(stats);
    let mut out = Vec::with_capacity(indices.len());
    for chunk in indices.chunks(batch.max(1)) {
        let x = view(pool, &identity(chunk), 0, &views, device)?.detach();
        out.extend(rows(f(x)));
    }
    Ok(out)
}

/// The frozen encoder's 512-d latents of clips `indices` (inference mode).
pub fn latents(
    encoder: &ResNetish18,
    pool: &Pool,
    indices: &[usize],
    stats: &ChannelStats,
    batch: usize,
    device: &Device,
) -> Result<Vec<Vec<f32>>, PoolError> {
    let encoder = encoder.valid();
    map_batches(pool, indices, stats, batch, device, &|x| {
        encoder.forward(x).latent
    })
}

/// A regressor's normalised predictions for clips `indices` (inference mode).
pub fn predict(
    model: &Regressor,
    pool: &Pool,
    indices: &[usize],
    stats: &ChannelStats,
    batch: usize,
    device: &Device,
) -> Result<Vec<Vec<f64>>, PoolError> {
    let model = model.valid();
    Ok(
        map_batches(pool, indices, stats, batch, device, &|x| model.forward(x))?
            .into_iter()
            .map(|r| r.into_iter().map(f64::from).collect())
            .collect(),
    )
}
