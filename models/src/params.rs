//! Which of a module's tensors are parameters. burn visits a BatchNorm's running mean and
//! variance as float tensors like any weight, and counts them in `num_params`; PyTorch keeps
//! them as buffers. Training must tell them apart (the optimiser and BYOL's moving average
//! touch parameters only) and so must a comparison with the reference's parameter counts:
//! both go by the tensor's name, the one thing that distinguishes them.

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::tensor::Tensor;

/// Whether the tensor named `name` (its field) is a BatchNorm running statistic.
pub fn is_running_statistic(name: &str) -> bool {
    matches!(name, "running_mean" | "running_var")
}

/// One float tensor of a module: its module path (`encoder.blocks.0.conv1.weight`), whether
/// it is a running statistic, its shape, and its value flattened (a reshape, not a copy).
pub struct Named {
    pub path: String,
    /// The parameter's id, by which an optimiser keeps its state.
    pub id: ParamId,
    pub running: bool,
    pub shape: Vec<usize>,
    pub value: Tensor<1>,
}

/// Follows the module path of each tensor as the visit enters and leaves submodules.
#[derive(Default)]
struct Walk {
    path: Vec<String>,
    out: Vec<Named>,
}

impl ModuleVisitor for Walk {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        let shape = value.dims().to_vec();
        let n: usize = shape.iter().product();
        self.out.push(Named {
            path: self.path.join("."),
            id: param.id,
            running: self.path.last().is_some_and(|n| is_running_statistic(n)),
            shape,
            value: value.reshape([n]),
        });
    }
}

/// Every float tensor of `module`, in the order burn visits them: the one path-following walk
/// that counting, BYOL's moving average and checkpoints share.
pub fn named_tensors<M: Module>(module: &M) -> Vec<Named> {
    let mut walk = Walk::default();
    module.visit(&mut walk);
    walk.out
}

/// The parameters an optimiser trains: every float tensor but the running statistics, as
/// PyTorch's `sum(p.numel() for p in model.parameters())` counts.
pub fn trainable_params<M: Module>(module: &M) -> usize {
    named_tensors(module)
        .iter()
        .filter(|t| !t.running)
        .map(|t| t.shape.iter().product::<usize>())
        .sum()
}
