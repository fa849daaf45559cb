//! BYOL's loss: for a prediction `p` of the target's projection `z` of the other view,
//! `2 - 2 cos(p, z)` (the squared distance of the two normalised vectors), averaged over the
//! batch, and symmetrised: each view predicts the other's target projection, and the two
//! losses add, as in BYOL's paper.

use burn::tensor::Tensor;

/// The per-direction loss, batch mean: (batch, d) predictions and (detached) targets.
pub fn regression_loss(prediction: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    let eps = 1e-12;
    let p = prediction.clone() / prediction.square().sum_dim(1).sqrt().clamp_min(eps);
    let z = target.clone() / target.square().sum_dim(1).sqrt().clamp_min(eps);
    let cos = (p * z).sum_dim(1);
    (cos.mul_scalar(-2.0).add_scalar(2.0)).mean()
}

/// Both directions: view 1's prediction of view 2's target projection, and the reverse.
pub fn symmetric_loss(
    prediction_1: Tensor<2>,
    prediction_2: Tensor<2>,
    target_1: Tensor<2>,
    target_2: Tensor<2>,
) -> Tensor<1> {
    regression_loss(prediction_1, target_2) + regression_loss(prediction_2, target_1)
}
