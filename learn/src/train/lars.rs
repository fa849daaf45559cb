//! LARS (You et al., 2017), the optimiser BYOL and AuRL pretrain with, which burn does not
//! have: SGD with momentum where each weight tensor's step is scaled by its trust ratio
//! `eta * ||w|| / ||g + wd * w||`, so that every layer moves by about the same fraction of its
//! norm whatever its gradient's scale. As BYOL's implementations do, biases and normalisation
//! parameters (the one-dimensional tensors) get neither weight decay nor the trust ratio.
//!
//! Per tensor `w` with gradient `g` and momentum buffer `m`:
//! - weights (rank > 1): `g <- g + wd * w`; then `g <- g * eta * ||w|| / ||g||` where both
//!   norms are positive (else `g` is left as it is);
//! - every tensor: `m <- momentum * m + g`, `w <- w - lr * m`.

use burn::config::Config;
use burn::optim::{LearningRate, ModuleOptimizer, Optimizer, RecordState, StateSink, StateSource};
use burn::tensor::{Device, Tensor};

#[derive(Config, Debug)]
pub struct LarsConfig {
    #[config(default = 0.9)]
    pub momentum: f64,
    /// The trust coefficient.
    #[config(default = 0.001)]
    pub eta: f64,
    #[config(default = 1.5e-6)]
    pub weight_decay: f64,
}

#[derive(Clone, Debug)]
pub struct Lars {
    momentum: f64,
    eta: f64,
    weight_decay: f64,
}

/// The momentum buffer of one tensor.
#[derive(Clone)]
pub struct LarsState<const D: usize> {
    pub momentum: Tensor<D>,
}

// By hand: burn's derive names paths inside burn-optim only. One tensor, named as burn's SGD
// names its momentum.
impl<const D: usize> RecordState for LarsState<D> {
    fn state_flatten(&self, prefix: &str, out: &mut StateSink) {
        out.push_tensor(prefix, "momentum", self.momentum.clone().into_data());
    }

    fn state_unflatten(prefix: &str, src: &mut StateSource, device: &Device) -> Option<Self> {
        Some(LarsState {
            momentum: Tensor::from_data(src.take_tensor(prefix, "momentum")?, device),
        })
    }
}

impl LarsConfig {
    pub fn build(&self) -> Lars {
        Lars {
            momentum: self.momentum,
            eta: self.eta,
            weight_decay: self.weight_decay,
        }
    }

    /// The whole-module optimiser.
    pub fn init(&self) -> ModuleOptimizer {
        ModuleOptimizer::from(self.build())
    }
}

impl Optimizer for Lars {
    type State<const D: usize> = LarsState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        // Biases and normalisation parameters are the rank-1 tensors of these networks.
        let adapted = D > 1;
        let grad = if adapted {
            let grad = grad.add(tensor.clone().mul_scalar(self.weight_decay));
            let w_norm = tensor.clone().square().sum().sqrt();
            let g_norm = grad.clone().square().sum().sqrt();
            let both = w_norm
                .clone()
                .greater_elem(0.0)
                .bool_and(g_norm.clone().greater_elem(0.0));
            // Never 0 / 0, even where the mask discards it.
            let ratio = w_norm
                .mul_scalar(self.eta)
                .div(g_norm.clamp_min(f32::MIN_POSITIVE));
            let trust = ratio.ones_like().mask_where(both, ratio);
            grad.mul(trust.unsqueeze())
        } else {
            grad
        };
        let momentum = match state {
            Some(s) => s.momentum.mul_scalar(self.momentum).add(grad),
            None => grad,
        };
        let tensor = tensor.sub(momentum.clone().mul_scalar(lr));
        (tensor, Some(LarsState { momentum }))
    }

    fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
        state.momentum = state.momentum.to_device(device);
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    /// Two steps on a weight and a bias against the arithmetic done by hand in f64: decay and
    /// trust ratio on the weight, neither on the bias, momentum on both.
    #[test]
    fn two_steps_equal_the_hand_computation_exclusions_included() {
        let device = Device::flex();
        let lars = LarsConfig::new()
            .with_weight_decay(0.1)
            .with_eta(0.01)
            .build();
        let w0 = [[1.0f64, -2.0], [0.5, 3.0]];
        let g0 = [[0.2f64, 0.1], [-0.4, 0.3]];
        let b0 = [0.5f64, -1.0];
        let gb = [0.3f64, 0.6];
        let lr = 0.5;

        // By hand.
        let flat = |m: [[f64; 2]; 2]| [m[0][0], m[0][1], m[1][0], m[1][1]];
        let (w, g) = (flat(w0), flat(g0));
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let step_weight = |w: [f64; 4], g: [f64; 4], m: Option<[f64; 4]>| {
            let g: Vec<f64> = g.iter().zip(&w).map(|(g, w)| g + 0.1 * w).collect();
            let trust = 0.01 * norm(&w) / norm(&g);
            let g: Vec<f64> = g.iter().map(|x| x * trust).collect();
            let m: [f64; 4] = std::array::from_fn(|i| m.map_or(0.0, |m| 0.9 * m[i]) + g[i]);
            (std::array::from_fn::<f64, 4, _>(|i| w[i] - lr * m[i]), m)
        };
        let (w1, m1) = step_weight(w, g, None);
        let (w2, _) = step_weight(w1, g, Some(m1));
        let b1: [f64; 2] = std::array::from_fn(|i| b0[i] - lr * gb[i]);
        let b2: [f64; 2] = std::array::from_fn(|i| b1[i] - lr * (0.9 * gb[i] + gb[i]));

        // By LARS.
        let weight = Tensor::<2>::from_floats(w0.map(|r| r.map(|x| x as f32)), &device);
        let grad = || Tensor::<2>::from_floats(g0.map(|r| r.map(|x| x as f32)), &device);
        let (weight, state) = lars.step(lr, weight, grad(), None);
        let (weight, _) = lars.step(lr, weight, grad(), state);
        let bias = Tensor::<1>::from_floats(b0.map(|x| x as f32), &device);
        let gbias = || Tensor::<1>::from_floats(gb.map(|x| x as f32), &device);
        let (bias, state) = lars.step(lr, bias, gbias(), None);
        let (bias, _) = lars.step(lr, bias, gbias(), state);

        for (got, want) in values(weight).iter().zip(&w2) {
            assert!(
                (f64::from(*got) - want).abs() < 1e-6,
                "{got} against {want}"
            );
        }
        for (got, want) in values(bias).iter().zip(&b2) {
            assert!(
                (f64::from(*got) - want).abs() < 1e-6,
                "{got} against {want}"
            );
        }
    }

    /// On a module, through burn's optimiser: the linear layer's bias takes the plain step
    /// (its gradient, times the rate), and its weight moves by eta x lr of its own norm.
    #[test]
    fn on_a_module_the_bias_steps_plainly_and_the_weight_by_its_trust_ratio() {
        use burn::nn::LinearConfig;
        use burn::optim::GradientsParams;
        let device = Device::flex().autodiff();
        let layer = aurl_models::seeded(&device, 0, |host| LinearConfig::new(3, 2).init(host));
        let (w0, b0) = (layer.weight.val(), layer.bias.as_ref().unwrap().val());
        let x = Tensor::<2>::from_floats([[1.0, 2.0, 3.0], [0.5, -1.0, 2.0]], &device);
        // d(sum of outputs)/d(bias) = the batch size for every output.
        let grads = GradientsParams::from_grads(layer.forward(x).sum().backward(), &layer);
        let mut optim = LarsConfig::new().with_weight_decay(0.0).init();
        let lr = 0.1;
        let layer = optim.step(lr, layer, grads);
        let b1 = values(layer.bias.as_ref().unwrap().val());
        for (after, before) in b1.iter().zip(values(b0)) {
            assert!(
                (before - after - 0.1 * 2.0).abs() < 1e-6,
                "{before} -> {after}"
            );
        }
        let step = (layer.weight.val() - w0.clone()).square().sum().sqrt();
        let norm = w0.square().sum().sqrt();
        let ratio = values(step)[0] / values(norm)[0];
        assert!((ratio - 0.001 * 0.1).abs() < 1e-7, "{ratio}");
    }

    /// A zero weight (or a zero gradient) has no trust ratio: the step is the plain one, not
    /// a NaN.
    #[test]
    fn a_zero_norm_leaves_the_gradient_as_it_is() {
        let device = Device::flex();
        let lars = LarsConfig::new().with_weight_decay(0.0).build();
        let (w, _) = lars.step(
            1.0,
            Tensor::<2>::zeros([2, 2], &device),
            Tensor::<2>::ones([2, 2], &device),
            None,
        );
        assert_eq!(values(w), vec![-1.0; 4]);
    }
}
