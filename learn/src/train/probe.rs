//! The linear probe: a linear map from frozen features (the encoder's 512-d latent) to the
//! normalised action, fitted with Adam as the paper does (lr 1e-4, weight decay 1e-4, batch
//! 1 024) on the train split, the loss the paper's error (squared error summed over the action's
//! dimensions, averaged over the batch). The features come in as plain rows, so that the probe
//! neither knows nor changes the encoder that made them: frozen means frozen here, including
//! its BatchNorm statistics (the reference code's probe let them drift).

use aurl_models::seeded;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum ProbeError {
    #[error("no train samples")]
    Empty,
    #[error("sample {index} has {found} values where the others have {expected}")]
    Ragged {
        index: usize,
        found: usize,
        expected: usize,
    },
    #[error("{features} feature rows against {targets} targets")]
    Count { features: usize, targets: usize },
    #[error("epoch {epoch}: the probe's loss is {loss}")]
    NotFinite { epoch: usize, loss: f32 },
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProbeConfig {
    pub lr: f64,
    pub weight_decay: f32,
    pub batch: usize,
    pub epochs: usize,
    /// The order of the samples in each epoch.
    pub seed: u64,
}

impl ProbeConfig {
    /// The paper's: Adam at lr 1e-4 with weight decay 1e-4, batch 1 024.
    pub fn paper(epochs: usize) -> Self {
        ProbeConfig {
            lr: 1e-4,
            weight_decay: 1e-4,
            batch: 1024,
            epochs,
            seed: 0,
        }
    }
}

fn width(rows: &[Vec<f32>]) -> Result<usize, ProbeError> {
    let expected = rows.first().ok_or(ProbeError::Empty)?.len();
    if let Some((index, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != expected) {
        return Err(ProbeError::Ragged {
            index,
            found: r.len(),
            expected,
        });
    }
    Ok(expected)
}

fn matrix(rows: &[&Vec<f32>], width: usize, device: &Device) -> Tensor<2> {
    let data: Vec<f32> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    Tensor::from_data(TensorData::new(data, [rows.len(), width]), device)
}

/// the paper's error of a batch: squared error summed over dimensions, mean over samples.
fn loss(prediction: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    (prediction - target).square().sum_dim(1).mean()
}

/// Fits a linear map from `features` to `targets` (both one row per sample) on `device` (an
/// autodiff device); returns it and each epoch's mean loss. The head starts from burn's
/// initialiser seeded by `config.seed` here, so that a probe is the same in any process,
/// whatever else the process initialised before it.
pub fn fit(
    features: &[Vec<f32>],
    targets: &[Vec<f32>],
    config: &ProbeConfig,
    device: &Device,
) -> Result<(Linear, Vec<f32>), ProbeError> {
    if features.len() != targets.len() {
        return Err(ProbeError::Count {
            features: features.len(),
            targets: targets.len(),
        });
    }
    let (inputs, outputs) = (width(features)?, width(targets)?);
    let mut head = seeded(device, config.seed, |host| {
        LinearConfig::new(inputs, outputs).init(host)
    });
    let mut optim = AdamConfig::new()
        .with_weight_decay(Some(WeightDecayConfig::new(config.weight_decay)))
        .init();
    let mut order: Vec<usize> = (0..features.len()).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut curve = Vec::with_capacity(config.epochs);
    for epoch in 0..config.epochs {
        order.shuffle(&mut rng);
        let (mut total, mut batches) = (0.0f32, 0);
        for chunk in order.chunks(config.batch.max(1)) {
            let x = matrix(
                &chunk.iter().map(|&i| &features[i]).collect::<Vec<_>>(),
                inputs,
                device,
            );
            let y = matrix(
                &chunk.iter().map(|&i| &targets[i]).collect::<Vec<_>>(),
                outputs,
                device,
            );
            let l = loss(head.forward(x), y);
            let value = super::scalar(&l);
            if !value.is_finite() {
                return Err(ProbeError::NotFinite { epoch, loss: value });
            }
            let grads = GradientsParams::from_grads(l.backward(), &head);
            head = optim.step(config.lr, head, grads);
            total += value;
            batches += 1;
        }
        curve.push(total / batches as f32);
    }
    Ok((head, curve))
}

/// The probe's predictions for `features`, one row each.
pub fn predict(
    head: &Linear,
    features: &[Vec<f32>],
    device: &Device,
) -> Result<Vec<Vec<f64>>, ProbeError> {
    let inputs = width(features)?;
    // Inference: without autodiff, whatever device the head was fitted on.
    let head = head.valid();
    let x = matrix(&features.iter().collect::<Vec<_>>(), inputs, device).detach();
    let y = head.forward(x);
    let outputs = y.dims()[1];
    let flat = y
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap_or_default();
    Ok(flat
        .chunks(outputs)
        .map(|r| r.iter().map(|&v| f64::from(v)).collect())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::actions::mse;
    use crate::train::baselines;
    use rand::RngExt;

    /// Targets a linear function of the features plus a little noise: the probe recovers
    /// them far better than Random does, and its loss falls.
    #[test]
    fn the_probe_recovers_a_linear_map_and_beats_random() {
        let device = Device::flex().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let w: Vec<Vec<f32>> = (0..3)
            .map(|_| (0..16).map(|_| rng.random_range(-0.3..0.3)).collect())
            .collect();
        let sample = |rng: &mut ChaCha8Rng| {
            let x: Vec<f32> = (0..16).map(|_| rng.random_range(-1.0..1.0)).collect();
            let y: Vec<f32> = w
                .iter()
                .map(|row| {
                    0.5 + row.iter().zip(&x).map(|(a, b)| a * b).sum::<f32>()
                        + rng.random_range(-0.01..0.01)
                })
                .collect();
            (x, y)
        };
        let (train_x, train_y): (Vec<_>, Vec<_>) = (0..512).map(|_| sample(&mut rng)).unzip();
        let (test_x, test_y): (Vec<_>, Vec<_>) = (0..128).map(|_| sample(&mut rng)).unzip();
        let config = ProbeConfig {
            lr: 1e-2,
            weight_decay: 1e-4,
            batch: 64,
            epochs: 40,
            seed: 1,
        };
        let (head, curve) = fit(&train_x, &train_y, &config, &device).unwrap();
        assert!(curve[curve.len() - 1] < 0.1 * curve[0], "{curve:?}");
        let predicted = predict(&head, &test_x, &device).unwrap();
        let truth: Vec<Vec<f64>> = test_y
            .iter()
            .map(|r| r.iter().map(|&v| f64::from(v)).collect())
            .collect();
        let train: Vec<Vec<f64>> = train_y
            .iter()
            .map(|r| r.iter().map(|&v| f64::from(v)).collect())
            .collect();
        let probe = mse(&truth, &predicted).unwrap();
        let random = mse(&truth, &baselines::random(&train, truth.len(), 2)).unwrap();
        println!("probe MSE {probe:.5}, random {random:.5}");
        assert!(probe < 0.05 * random, "{probe} against {random}");
    }

    /// A probe does not depend on what the process drew from burn's generator before it: the
    /// bug that made `aurl probe` differ from the protocol's probe stage with the same settings.
    #[test]
    fn a_probe_is_the_same_whatever_was_initialised_before_it() {
        let device = Device::flex().autodiff();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (x, y): (Vec<Vec<f32>>, Vec<Vec<f32>>) = (0..32)
            .map(|_| {
                let x: Vec<f32> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
                (x.clone(), vec![x[0] * 0.5, x[3]])
            })
            .unzip();
        let config = ProbeConfig {
            lr: 1e-2,
            weight_decay: 1e-4,
            batch: 8,
            epochs: 3,
            seed: 3,
        };
        let (_, first) = fit(&x, &y, &config, &device).unwrap();
        // Another seed and draw in between (under the generator's lock, so as not to draw into
        // a test running beside this one).
        let _ = seeded(&device, 77, |host| LinearConfig::new(40, 9).init(host));
        let (_, second) = fit(&x, &y, &config, &device).unwrap();
        assert_eq!(first, second);
    }

    #[test]
    fn mismatched_or_empty_inputs_are_errors() {
        let device = Device::flex().autodiff();
        let c = ProbeConfig::paper(1);
        assert_eq!(fit(&[], &[], &c, &device).unwrap_err(), ProbeError::Empty);
        assert!(matches!(
            fit(&[vec![1.0]], &[], &c, &device),
            Err(ProbeError::Count { .. })
        ));
        assert!(matches!(
            fit(
                &[vec![1.0], vec![1.0, 2.0]],
                &[vec![0.0], vec![0.0]],
                &c,
                &device
            ),
            Err(ProbeError::Ragged { index: 1, .. })
        ));
        assert!(matches!(
            fit(&[vec![f32::NAN]], &[vec![0.0]], &c, &device),
            Err(ProbeError::NotFinite { epoch: 0, .. })
        ));
    }
}
