//! BYOL steps on a small problem: the loss falls, the step count and schedule advance, and a
//! loss that is not a number stops training at its step.

use aurl_learn::train::ema::Decay;
use aurl_learn::train::lars::LarsConfig;
use aurl_learn::train::pretrain::{PretrainError, Pretrainer};
use aurl_learn::train::schedule::WarmupCosine;
use aurl_models::ByolConfig;

mod common;
use burn::tensor::{Device, Distribution, Tensor};

fn config() -> ByolConfig {
    common::small_byol()
}

/// Two noisy views of the same structured inputs (each row a band pattern of its own): the
/// online network learns to predict the target's projection, and the loss falls.
#[test]
fn the_byol_loss_falls_on_two_views_of_the_same_inputs() {
    let device = Device::flex().autodiff();
    device.seed(7);
    let schedule = WarmupCosine {
        peak: 0.5,
        warmup_steps: 5,
        total_steps: 60,
    };
    let mut trainer = Pretrainer::new(
        &config(),
        &LarsConfig::new(),
        schedule,
        Decay::constant(0.99),
        &device,
        7,
    )
    .unwrap();
    let base = Tensor::<4>::random([16, 2, 4, 14], Distribution::Normal(0.0, 1.0), &device);
    let mut losses = Vec::new();
    for _ in 0..60 {
        let noise = || Tensor::<4>::random([16, 2, 4, 14], Distribution::Normal(0.0, 0.3), &device);
        let report = trainer
            .step(base.clone() + noise(), base.clone() + noise())
            .unwrap();
        losses.push(report.loss);
    }
    assert_eq!(trainer.steps_done(), 60);
    let first: f32 = losses[..5].iter().sum::<f32>() / 5.0;
    let last: f32 = losses[55..].iter().sum::<f32>() / 5.0;
    println!("BYOL loss: first five steps {first:.3}, last five {last:.3}");
    assert!(last < 0.5 * first, "{first} -> {last}: {losses:?}");
}

#[test]
fn a_loss_that_is_not_a_number_stops_at_its_step() {
    let device = Device::flex().autodiff();
    let schedule = WarmupCosine {
        peak: 0.1,
        warmup_steps: 1,
        total_steps: 10,
    };
    let mut trainer = Pretrainer::new(
        &config(),
        &LarsConfig::new(),
        schedule,
        Decay::constant(0.99),
        &device,
        7,
    )
    .unwrap();
    let x = Tensor::<4>::random([4, 2, 4, 14], Distribution::Normal(0.0, 1.0), &device);
    trainer.step(x.clone(), x.clone()).unwrap();
    let nan = x.clone().mul_scalar(f32::NAN);
    match trainer.step(nan, x) {
        Err(PretrainError::NotFinite { step, .. }) => assert_eq!(step, 1),
        other => panic!("{other:?}"),
    }
    assert_eq!(trainer.steps_done(), 1);
}
