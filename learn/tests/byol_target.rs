//! BYOL's target network and its three pitfalls in burn: the moving average is exact and
//! moves parameters only; no gradient reaches the target; the target's BatchNorm statistics
//! are its own; and the target normalises with its batch's statistics, as in training.

use aurl_learn::train::ema::{self, EmaError, named_parameters};
use aurl_learn::train::method::byol::{regression_loss, symmetric_loss};
use aurl_models::ByolConfig;

mod common;
use burn::tensor::{Device, Distribution, Tensor};

fn config() -> ByolConfig {
    common::small_byol()
}

fn values(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn the_average_is_exact_and_moves_parameters_only() {
    let device = Device::flex();
    let c = config();
    let online = c.init_online(&device);
    let target = ema::update(c.init_target(&device), &online, 0.0).unwrap();
    let online_params = named_parameters(&online);
    let target_params = named_parameters(&target);
    // The target is the online network without its predictor, value for value.
    assert_eq!(
        target_params.len(),
        online_params
            .iter()
            .filter(|p| !p.0.starts_with("predictor"))
            .count()
    );
    for (name, t, _) in &target_params {
        let o = &online_params.iter().find(|p| &p.0 == name).unwrap().1;
        assert_eq!(values(t.clone()), values(o.clone()), "{name}");
    }
    assert!(target_params.iter().all(|p| !p.0.ends_with("running_mean")));

    // Toward another network, by 1 - 0.99, element by element.
    let other = c.init_online(&device);
    let before = named_parameters(&target);
    let moved = ema::update(target, &other, 0.99).unwrap();
    let other_params = named_parameters(&other);
    for (name, t, _) in named_parameters(&moved) {
        let old = values(before.iter().find(|p| p.0 == name).unwrap().1.clone());
        let new = values(other_params.iter().find(|p| p.0 == name).unwrap().1.clone());
        for ((got, o), n) in values(t).iter().zip(&old).zip(&new) {
            let want = 0.99 * f64::from(*o) + 0.01 * f64::from(*n);
            assert!(
                (f64::from(*got) - want).abs() <= 1e-6 * (1.0 + want.abs()),
                "{name}"
            );
        }
    }
}

#[test]
fn a_target_of_another_architecture_or_a_bad_decay_is_refused() {
    let device = Device::flex();
    let narrow = config().init_target(&device);
    let mut wide = config();
    wide.encoder.width = 0.125;
    let online = wide.init_online(&device);
    assert!(matches!(
        ema::update(narrow, &online, 0.99),
        Err(EmaError::Shape { .. })
    ));
    let target = config().init_target(&device);
    assert_eq!(
        ema::update(target, &config().init_online(&device), 1.5).unwrap_err(),
        EmaError::Decay(1.5)
    );
}

#[test]
fn no_gradient_reaches_the_target_and_its_batch_norm_is_its_own() {
    let device = Device::flex().autodiff();
    let c = config();
    let online = c.init_online(&device);
    let target = ema::update(c.init_target(&device), &online, 0.0).unwrap();
    let x1 = Tensor::<4>::random([4, 2, 4, 14], Distribution::Normal(0.0, 1.0), &device);
    let x2 = Tensor::<4>::random([4, 2, 4, 14], Distribution::Normal(0.0, 1.0), &device);
    let online_mean = values(online.encoder.bn1.running_mean.value());
    let loss = symmetric_loss(
        online.forward(x1.clone()),
        online.forward(x2.clone()),
        target.forward(x1),
        target.forward(x2),
    );
    let grads = loss.backward();
    assert!(online.encoder.conv1.weight.val().grad(&grads).is_some());
    assert!(online.predictor.fc2.weight.val().grad(&grads).is_some());
    assert!(target.encoder.conv1.weight.val().grad(&grads).is_none());
    assert!(target.projector.fc1.weight.val().grad(&grads).is_none());
    // The target's forward passes moved its own running mean, not the online network's
    // (which moved with the online passes only).
    let target_mean = values(target.encoder.bn1.running_mean.value());
    let online_after = values(online.encoder.bn1.running_mean.value());
    assert_ne!(target_mean, vec![0.0; target_mean.len()]);
    assert_ne!(online_after, online_mean);
}

/// The target normalises each feature by its batch's mean and variance (training mode, no
/// gradient), not by its running statistics, which would leave an uncentred input uncentred.
#[test]
fn the_target_normalises_with_batch_statistics() {
    let device = Device::flex().autodiff();
    let target = config().init_target(&device);
    let h = Tensor::<2>::random(
        [16, target.projector.bn.gamma.dims()[0]],
        Distribution::Normal(3.0, 2.0),
        &device,
    );
    let y = target.projector.bn.forward(h);
    let means = values(y.clone().mean_dim(0).reshape([-1]));
    assert!(means.iter().all(|m| m.abs() < 1e-4), "{:?}", &means[..4]);
    let vars = values(y.var(0).reshape([-1]));
    assert!(
        vars.iter().all(|v| (v - 1.0).abs() < 0.1),
        "{:?}",
        &vars[..4]
    );
}

/// 2 - 2 cos per direction: 0 for the same direction, 2 at right angles, 4 opposed; the
/// symmetric loss adds both directions.
#[test]
fn the_loss_is_two_minus_twice_the_cosine_per_direction() {
    let device = Device::flex();
    let t = |rows: [[f32; 2]; 2]| Tensor::<2>::from_floats(rows, &device);
    let same = regression_loss(t([[1.0, 0.0], [0.0, 3.0]]), t([[2.0, 0.0], [0.0, 1.0]]));
    assert!(values(same)[0].abs() < 1e-6);
    let right = regression_loss(t([[1.0, 0.0], [0.0, 1.0]]), t([[0.0, 5.0], [2.0, 0.0]]));
    assert!((values(right)[0] - 2.0).abs() < 1e-6);
    let both = symmetric_loss(
        t([[1.0, 0.0], [1.0, 0.0]]),
        t([[1.0, 0.0], [1.0, 0.0]]),
        t([[-1.0, 0.0], [-1.0, 0.0]]),
        t([[1.0, 1.0], [1.0, 1.0]]),
    );
    // View 1 against target 2: 2 - 2 cos 45 degrees; view 2 against target 1: 4.
    let want = 2.0 - 2.0 * std::f32::consts::FRAC_1_SQRT_2 + 4.0;
    assert!((values(both)[0] - want).abs() < 1e-5);
}
