//! A seed fixes the initial weights (`aurl_models::seeded`). In a binary of their own: the host's
//! generator is one for the process, and another test drawing on it at the same time would
//! change what these draw.

use aurl_models::{EncoderConfig, seeded};
use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};
use std::sync::{Mutex, MutexGuard};

/// One test at a time: one of them reseeds the generator outside `seeded`.
fn serial() -> MutexGuard<'static, ()> {
    static SERIAL: Mutex<()> = Mutex::new(());
    SERIAL
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Every float parameter's values, in visiting order.
struct Values(Vec<Vec<f32>>);

impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0
            .push(param.val().into_data().try_to_vec::<f32>().expect("float"));
    }
}

fn values<M: Module>(module: &M) -> Vec<Vec<f32>> {
    let mut v = Values(Vec::new());
    module.visit(&mut v);
    v.0
}

const CONFIG: EncoderConfig = EncoderConfig {
    in_channels: 2,
    width: 0.0625,
};

#[test]
fn a_seed_gives_the_same_weights_whatever_was_drawn_before() {
    let _serial = serial();
    let device = Device::flex().autodiff();
    let first = seeded(&device, 5, |d| CONFIG.init(d));
    // Draws in between must not matter: the seed is set where the weights are drawn.
    let _ = seeded(&device, 6, |d| CONFIG.init(d));
    let again = seeded(&device, 5, |d| CONFIG.init(d));
    let other = seeded(&device, 6, |d| CONFIG.init(d));
    assert!(
        values(&first) == values(&again),
        "seed 5 drew other weights the second time"
    );
    assert!(
        values(&first) != values(&other),
        "seeds 5 and 6 drew the same weights"
    );
}

/// A moved parameter is a leaf of its own: a second backward pass finds its graph.
#[test]
fn a_seeded_module_takes_one_backward_pass_after_another() {
    let _serial = serial();
    use burn::nn::LinearConfig;
    let device = Device::flex().autodiff();
    let linear = seeded(&device, 1, |d| LinearConfig::new(3, 2).init(d));
    for pass in 0..2 {
        let loss = linear.forward(Tensor::<2>::ones([4, 3], &device)).sum();
        let grads = loss.backward();
        assert!(linear.weight.val().grad(&grads).is_some(), "pass {pass}");
    }
}

#[test]
fn the_weights_are_drawn_before_they_move_and_keep_their_gradients() {
    let _serial = serial();
    let device = Device::flex().autodiff();
    let encoder = seeded(&device, 5, |d| CONFIG.init(d));
    // Drawing again on the device after a reseed would give other numbers if any
    // parameter were still lazy.
    device.seed(99);
    let drawn = values(&encoder);
    assert!(
        drawn == values(&seeded(&device, 5, |d| CONFIG.init(d))),
        "a parameter was still lazy when it moved"
    );
    let mut requiring = 0;
    struct Grads<'a>(&'a mut usize);
    impl ModuleVisitor for Grads<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if param.val().is_require_grad() {
                *self.0 += 1;
            }
        }
    }
    encoder.visit(&mut Grads(&mut requiring));
    assert!(
        requiring > 0,
        "no parameter of the moved encoder takes a gradient"
    );
}
