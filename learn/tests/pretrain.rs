//! Pretraining steps of every registered method on a small problem: the loss falls without the
//! representation collapsing, a run saved and restored goes on as if never stopped, each
//! method's checkpoint holds its networks under the reference's names, and a loss that is not a
//! number stops training at its step.

use aurl_learn::train::ema::Decay;
use aurl_learn::train::lars::LarsConfig;
use aurl_learn::train::method::SslMethod;
use aurl_learn::train::pretrain::{MODEL_FILE, PretrainError, Pretrainer};
use aurl_learn::train::schedule::WarmupCosine;
use aurl_models::ByolConfig;
use burn::tensor::{Device, Distribution, Tensor};
use strum::VariantArray;

mod common;

/// Held by each test: a device's random generator is the process's, so a test drawing while
/// another initialises its networks from a seed would change the other's draws.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn config() -> ByolConfig {
    common::small_byol()
}

fn trainer(method: SslMethod, device: &Device, peak: f64, steps: usize) -> Pretrainer {
    let schedule = WarmupCosine {
        peak,
        warmup_steps: 5.min(steps / 2),
        total_steps: steps,
    };
    Pretrainer::new(
        method,
        &config(),
        &LarsConfig::new(),
        schedule,
        Decay::constant(0.99),
        device,
        7,
    )
    .unwrap()
}

/// Inputs of 16 rows, each a band pattern of its own, and noisy views of them.
struct Toy {
    base: Tensor<4>,
}

impl Toy {
    fn new(device: &Device) -> Self {
        Toy {
            base: Tensor::<4>::random([16, 2, 4, 14], Distribution::Normal(0.0, 1.0), device),
        }
    }

    fn view(&self) -> Tensor<4> {
        let noise = Tensor::<4>::random(
            [16, 2, 4, 14],
            Distribution::Normal(0.0, 0.3),
            &self.base.device(),
        );
        self.base.clone() + noise
    }
}

/// The mean over dimensions of the batch's standard deviation of the l2-normalised online
/// projections, what the loss compares: about `1 / sqrt(d)` for outputs spread over the sphere,
/// 0 for a network collapsed to one point (SimSiam's paper monitors the same).
fn spread(trainer: &Pretrainer, x: Tensor<4>) -> f64 {
    let z = trainer.project(x);
    let z = z.clone() / z.square().sum_dim(1).sqrt().clamp_min(1e-12);
    let std = z.var(0).sqrt().mean();
    f64::from(std.into_scalar::<f32>())
}

/// Two noisy views of the same structured inputs: each method's loss falls by a good part of
/// its range, and the encoder's features stay spread (no collapse to a point).
#[test]
fn every_method_s_loss_falls_on_two_views_of_the_same_inputs_without_collapse() {
    let _serial = one_at_a_time();
    for &method in SslMethod::VARIANTS {
        let device = Device::flex().autodiff();
        device.seed(7);
        let toy = Toy::new(&device);
        let mut trainer = trainer(method, &device, 0.5, 60);
        let mut losses = Vec::new();
        for _ in 0..60 {
            losses.push(trainer.step(toy.view(), toy.view()).unwrap().loss);
        }
        assert_eq!(trainer.steps_done(), 60);
        let first: f32 = losses[..5].iter().sum::<f32>() / 5.0;
        let last: f32 = losses[55..].iter().sum::<f32>() / 5.0;
        let spread = spread(&trainer, toy.view());
        let floor = 1.0 / (aurl_models::heads::PROJECTION as f64).sqrt();
        println!(
            "{method}: loss first five steps {first:.3}, last five {last:.3}; feature spread {spread:.4} (1/sqrt(d) = {floor:.4})"
        );
        // Both losses fall towards their minimum: BYOL's 0 (from about 4), SimSiam's -1 (from
        // about 0).
        let (minimum, range) = match method {
            SslMethod::Byol => (0.0, 4.0),
            SslMethod::SimSiam => (-1.0, 1.0),
        };
        assert!(
            last - minimum < 0.5 * (first - minimum) && first - last > 0.1 * range,
            "{method}: {first} -> {last}: {losses:?}"
        );
        assert!(spread > 0.5 * floor, "{method}: collapsed, spread {spread}");
    }
}

/// Ten steps in one go, and five, a save, a restore and five more: the same losses, bit for
/// bit, and the same encoder (networks and the optimiser's momentum are saved whole).
#[test]
fn a_restored_run_goes_on_as_if_never_stopped() {
    let _serial = one_at_a_time();
    for &method in SslMethod::VARIANTS {
        let device = Device::flex().autodiff();
        device.seed(3);
        let toy = Toy::new(&device);
        let views: Vec<(Tensor<4>, Tensor<4>)> =
            (0..10).map(|_| (toy.view(), toy.view())).collect();
        let mut whole = trainer(method, &device, 0.3, 10);
        let straight: Vec<f32> = views
            .iter()
            .map(|(a, b)| whole.step(a.clone(), b.clone()).unwrap().loss)
            .collect();

        let dir =
            std::env::temp_dir().join(format!("aurl-pretrain-{}-{method}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut first = trainer(method, &device, 0.3, 10);
        let mut resumed: Vec<f32> = views[..5]
            .iter()
            .map(|(a, b)| first.step(a.clone(), b.clone()).unwrap().loss)
            .collect();
        first.save(&dir, Default::default()).unwrap();
        let schedule = WarmupCosine {
            peak: 0.3,
            warmup_steps: 5,
            total_steps: 10,
        };
        let mut second = Pretrainer::restore(
            method,
            &config(),
            &LarsConfig::new(),
            schedule,
            Decay::constant(0.99),
            &device,
            &dir,
            5,
        )
        .unwrap();
        resumed.extend(
            views[5..]
                .iter()
                .map(|(a, b)| second.step(a.clone(), b.clone()).unwrap().loss),
        );
        assert_eq!(resumed, straight, "{method}");
        let x = toy.view();
        let (e1, e2) = (
            whole.encoder().forward(x.clone()).latent,
            second.encoder().forward(x).latent,
        );
        e1.into_data().assert_eq(&e2.into_data(), true);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// BYOL's checkpoint holds the online and the target network; SimSiam's the online network
/// alone, under the same names (so that an evaluation reads either's encoder); BYOL cannot be
/// restored from SimSiam's file, and the error names the missing target tensor.
#[test]
fn each_method_s_checkpoint_holds_its_networks_under_the_reference_names() {
    let _serial = one_at_a_time();
    let device = Device::flex().autodiff();
    let mut names = Vec::new();
    for &method in SslMethod::VARIANTS {
        let dir = std::env::temp_dir().join(format!(
            "aurl-pretrain-names-{}-{method}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        trainer(method, &device, 0.1, 2)
            .save(&dir, Default::default())
            .unwrap();
        let bytes = std::fs::read(dir.join(MODEL_FILE)).unwrap();
        let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let mut these: Vec<String> = file.names().into_iter().map(String::from).collect();
        these.sort();
        names.push((method, these, dir));
    }
    let (byol, simsiam) = (&names[0], &names[1]);
    assert_eq!((byol.0, simsiam.0), (SslMethod::Byol, SslMethod::SimSiam));
    let online = |n: &[String]| -> Vec<String> {
        n.iter()
            .filter(|n| n.starts_with("online_"))
            .cloned()
            .collect()
    };
    assert!(
        byol.1
            .iter()
            .any(|n| n == "target_encoder.net.conv1.weight")
    );
    assert!(byol.1.iter().any(|n| n == "online_predictor.3.bias"));
    assert_eq!(online(&simsiam.1), simsiam.1, "SimSiam keeps no target");
    assert_eq!(online(&simsiam.1), online(&byol.1));
    let schedule = WarmupCosine {
        peak: 0.1,
        warmup_steps: 0,
        total_steps: 2,
    };
    let err = Pretrainer::restore(
        SslMethod::Byol,
        &config(),
        &LarsConfig::new(),
        schedule,
        Decay::constant(0.99),
        &device,
        &simsiam.2,
        0,
    )
    .err()
    .expect("BYOL needs a target");
    assert!(
        err.to_string().contains("no tensor target_encoder"),
        "{err}"
    );
    for (_, _, dir) in &names {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn a_loss_that_is_not_a_number_stops_at_its_step() {
    let _serial = one_at_a_time();
    for &method in SslMethod::VARIANTS {
        let device = Device::flex().autodiff();
        let mut trainer = trainer(method, &device, 0.1, 10);
        let x = Tensor::<4>::random([4, 2, 4, 14], Distribution::Normal(0.0, 1.0), &device);
        trainer.step(x.clone(), x.clone()).unwrap();
        let nan = x.clone().mul_scalar(f32::NAN);
        match trainer.step(nan, x) {
            Err(PretrainError::NotFinite {
                step, method: m, ..
            }) => {
                assert_eq!((step, m), (1, method))
            }
            other => panic!("{method}: {other:?}"),
        }
        assert_eq!(trainer.steps_done(), 1);
    }
}
