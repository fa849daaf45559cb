//! A seed's initial weights, the same on every device.
//!
//! burn draws a module's initial weights from the generator of the device it is built on, and
//! the backends' generators differ: `flex` keeps one on the host, the CubeCL backends (wgpu,
//! CUDA) seed a generator on the device that draws other numbers from the same seed. A run
//! started with `--seed 7` on a GPU would then train another network than the same command on
//! the CPU, and no comparison between the two would mean anything.
//!
//! So weights are drawn where the device does not matter, on `flex`, then moved. burn's
//! initialisers are lazy (a parameter is drawn when it is first read), and moving a parameter
//! that was never read only moves its initialiser, which would draw on the target device after
//! all: every parameter is read on the host first.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Bool, Device, Int, Tensor};
use std::sync::Mutex;

/// The module `init` builds, its weights drawn on the host from `seed`, then moved to `device`
/// (with `device`'s autodiff context: parameters that take gradients keep taking them).
///
/// The host's generator is one for the whole process: two threads seeding it at once would
/// each draw from the other's stream, so the seeding and the drawing hold a lock. (A draw
/// elsewhere on `flex` that does not go through here can still come between them.)
pub fn seeded<M: Module>(device: &Device, seed: u64, init: impl FnOnce(&Device) -> M) -> M {
    static HOST_GENERATOR: Mutex<()> = Mutex::new(());
    let host = Device::flex().with_autodiff_context_from(device);
    let module = {
        let _drawing = HOST_GENERATOR
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        host.seed(seed);
        let module = init(&host);
        module.visit(&mut Draw);
        module
    };
    // `fork`, not `to_device`: a moved parameter would be the output of a recorded move, not a
    // leaf of its own, and the first backward pass would consume the move.
    module.fork(device)
}

/// Reads every parameter, which draws those still lazy.
struct Draw;

impl ModuleVisitor for Draw {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }

    fn visit_int<const D: usize>(&mut self, param: &Param<Tensor<D, Int>>) {
        let _ = param.val();
    }

    fn visit_bool<const D: usize>(&mut self, param: &Param<Tensor<D, Bool>>) {
        let _ = param.val();
    }
}
