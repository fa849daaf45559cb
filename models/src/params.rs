//! Which of a module's tensors are parameters. burn visits a BatchNorm's running mean and
//! variance as float tensors like any weight, and counts them in `num_params`; PyTorch keeps
//! them as buffers. Training must tell them apart (the optimiser and BYOL's moving average
//! touch parameters only) and so must a comparison with the reference's parameter counts:
//! both go by the tensor's name, the one thing that distinguishes them.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;

/// Whether the tensor named `name` (its field) is a BatchNorm running statistic.
pub fn is_running_statistic(name: &str) -> bool {
    matches!(name, "running_mean" | "running_var")
}

/// Follows the module path of each tensor as the visit enters and leaves submodules.
#[derive(Default)]
struct Counter {
    path: Vec<String>,
    trainable: usize,
}

impl ModuleVisitor for Counter {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if !self.path.last().is_some_and(|n| is_running_statistic(n)) {
            self.trainable += param.shape().num_elements();
        }
    }
}

/// The parameters an optimiser trains: every float tensor but the running statistics, as
/// PyTorch's `sum(p.numel() for p in model.parameters())` counts.
pub fn trainable_params<M: Module>(module: &M) -> usize {
    let mut counter = Counter::default();
    module.visit(&mut counter);
    counter.trainable
}
