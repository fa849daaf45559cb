//! The other training backends against the CPU's (`flex`): burn's wgpu backend, the GPU code
//! path, on Mesa's software Vulkan (lavapipe, `--device wgpu:cpu`), and its tch backend,
//! libtorch, on the CPU (`--device tch`). For each, the same seed gives the same weights; one
//! BYOL step gives the same loss and the same gradient of every parameter; `aurl pretrain` and
//! `aurl probe` run end to end; a run started on one device resumes on the other.
//!
//! The kernels differ between the backends (their reductions add in other orders, and each
//! has convolutions of its own), so they agree to float32 rounding, not bit for bit.
//! BYOL's loss at initialisation sums about 10^4 products per unit through 17 convolutions
//! and batch normalisations; float32 keeps 7 digits, so a relative difference of 1e-4 is a few
//! hundred units in the last place of each reduction; a parameter group's gradient is held to
//! 2e-2 of its own norm, for the reason [`GRADIENT_TOLERANCE`] gives. A wrong kernel, a
//! transposed weight or a gradient that does not reach a layer misses those by orders of
//! magnitude.
//!
//! The runs' losses are printed against the CPU's, not compared: the fixture's batches (4 of
//! the reference code's crops) are so ill-conditioned that rounding alone moves the loss by
//! percents. Multiplying the first batch's values by 1 - ε, 1 and 1 + ε in turn (ε = 1.19e-7,
//! float32's machine epsilon) moved flex's own step-0 loss from 4.1308 to 4.0687 (relative
//! 1.5e-2). libtorch gave 4.0475 (2.0e-2 from flex), and wgpu 4.1359, 4.1980 and 4.0002 in
//! three runs (with and without burn's fusion): some of wgpu's kernels are not bitwise
//! reproducible (burn-cubecl's whole-tensor sum, for one, adds with float atomics; the kernel
//! that moves step 0 is not known). On random views (batch 4 or 8; crops and whole clips;
//! widths 0.0625 and 0.125) the same nudge moved the loss by at most 1.6e-6, and libtorch
//! agreed with flex to 2.5e-6 (both measured once, with the views scaled by a change to the
//! code that is not committed). A tolerance on the runs' losses could not tell a wrong kernel
//! from rounding; the fixed views above can.
//!
//! `cargo xtask test` installs lavapipe and runs the wgpu tests (`--features aurl/wgpu`);
//! `cargo xtask test --torch` sets up libtorch and adds the tch tests (`--features aurl/tch`).

// The comparisons build in every build, so that the default build's clippy reads them; the
// tests that call them need a backend's feature.
#![cfg_attr(
    not(any(feature = "wgpu", feature = "tch")),
    allow(dead_code, unused_imports)
)]

mod cli;

use aurl_learn::train::ema::Decay;
use aurl_learn::train::method::Objective;
use aurl_learn::train::method::byol::Byol;
use aurl_models::{ByolConfig, EncoderConfig, Representation};
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use cli::{aurl, fixture, losses, pretrain_args, scratch, text};
use rand::{RngExt, SeedableRng};
use std::collections::BTreeMap;
use std::path::Path;

/// The loss's tolerance, relative to the loss.
const LOSS_TOLERANCE: f64 = 1e-4;
/// A parameter group's gradient's tolerance, relative to its norm. The stem's is the furthest
/// from agreeing (9.45e-3 seen on lavapipe): max-pooling's backward pass sends each window's
/// gradient to one of its maxima, and after the ReLU many windows tie at zero, where the two
/// backends pick different ones; the loss itself agrees to 1.2e-7.
const GRADIENT_TOLERANCE: f64 = 2e-2;

fn config() -> ByolConfig {
    ByolConfig {
        encoder: EncoderConfig {
            in_channels: 2,
            width: 0.125,
        },
        representation: Representation::Pooled,
    }
}

/// Two fixed views of a batch of 8 whole clips (2 microphones, 16 bands, 113 frames), the same
/// numbers on every device. Whole clips, not the reference code's 4 x 14 crops: on crops the
/// last stages are 1 x 1 a sample, and batch normalisation over 8 values that are nearly one
/// divides rounding by a tiny deviation (a relative difference in the loss of 7e-3 was seen
/// there, against 1.2e-7 on whole clips).
fn views(device: &Device) -> (Tensor<4>, Tensor<4>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let shape = [8, 2, 16, 113];
    let mut view = || {
        let values: Vec<f32> = (0..shape.iter().product::<usize>())
            .map(|_| rng.random_range(-2.0f32..2.0))
            .collect();
        Tensor::<4>::from_data(TensorData::new(values, shape), device)
    };
    (view(), view())
}

fn byol(device: &Device) -> Byol {
    Byol::new(&config(), Decay::constant(0.99), device, 11).unwrap()
}

/// Every float parameter of a module by its path, with its values, or its gradient in
/// `grads`.
struct ByPath<'a> {
    path: Vec<String>,
    grads: Option<&'a GradientsParams>,
    found: BTreeMap<String, Vec<f32>>,
}

impl ModuleVisitor for ByPath<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let tensor = match self.grads {
            Some(grads) => match grads.get::<D>(param.id) {
                Some(g) => g,
                None => return,
            },
            None => param.val(),
        };
        let name = self.path.join(".");
        let values = tensor
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap();
        self.found.insert(name, values);
    }
}

fn by_path<M: Module>(module: &M, grads: Option<&GradientsParams>) -> BTreeMap<String, Vec<f32>> {
    let mut visitor = ByPath {
        path: Vec::new(),
        grads,
        found: BTreeMap::new(),
    };
    module.visit(&mut visitor);
    visitor.found
}

/// The initial weights, and the loss and every parameter's gradient of one BYOL step, on
/// `device`.
type Values = BTreeMap<String, Vec<f32>>;
fn loss_and_gradients(device: &Device) -> (Values, f64, Values) {
    let byol = byol(device);
    let weights = by_path(&byol.online, None);
    let (a, b) = views(device);
    let loss = byol.loss(a, b);
    let value = f64::from(loss.clone().into_scalar::<f32>());
    let grads = GradientsParams::from_grads(loss.backward(), &byol.online);
    (weights, value, by_path(&byol.online, Some(&grads)))
}

fn norm(v: &[f32]) -> f64 {
    v.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt()
}

/// The same seed gives `device` flex's weights, and one step flex's loss and gradients.
fn same_weights_loss_and_gradients_as_flex(device: Device) {
    let flex = Device::flex().autodiff();
    let (cpu_weights, cpu_loss, cpu_grads) = loss_and_gradients(&flex);
    let (gpu_weights, gpu_loss, gpu_grads) = loss_and_gradients(&device.autodiff());

    // Drawn on the host and moved: bit for bit.
    assert_eq!(
        cpu_weights.keys().collect::<Vec<_>>(),
        gpu_weights.keys().collect::<Vec<_>>()
    );
    assert!(cpu_weights.len() > 60, "{} parameters", cpu_weights.len());
    for (name, cpu) in &cpu_weights {
        assert!(
            cpu == &gpu_weights[name],
            "{name}: the same seed drew other weights"
        );
    }

    let relative = (gpu_loss - cpu_loss).abs() / cpu_loss.abs();
    println!("BYOL loss: flex {cpu_loss}, the other {gpu_loss}, relative {relative:.2e}");
    assert!(cpu_loss.is_finite() && cpu_loss > 0.0, "{cpu_loss}");
    assert!(relative < LOSS_TOLERANCE, "{cpu_loss} against {gpu_loss}");

    // Every parameter takes a gradient on both, and each agrees.
    assert_eq!(
        cpu_grads.keys().collect::<Vec<_>>(),
        gpu_grads.keys().collect::<Vec<_>>()
    );
    // All but the running statistics and the encoder's last linear layer, which the pooled
    // features BYOL learns from skip.
    let without: Vec<&String> = cpu_weights
        .keys()
        .filter(|name| !cpu_grads.contains_key(*name))
        .filter(|name| !name.ends_with(".running_mean") && !name.ends_with(".running_var"))
        .collect();
    assert!(
        without.len() == 2 && without.iter().all(|name| name.starts_with("encoder.fc.")),
        "parameters without a gradient: {without:?}"
    );
    // Compared by parameter group (the stem, each residual block, each layer of the two
    // heads), as the difference's norm against the gradient's: within one tensor, a bias whose
    // gradient is a sum that nearly cancels (a normalisation's shift, zero in exact arithmetic
    // where batch normalisation follows) is rounding alone, a percent of a tiny number.
    let group = |name: &str| -> String {
        let parts: Vec<&str> = name.split('.').collect();
        let depth = if parts.get(1) == Some(&"blocks") {
            3
        } else {
            2
        };
        parts[..depth.min(parts.len() - 1)].join(".")
    };
    let mut groups: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for (name, cpu) in &cpu_grads {
        let gpu = &gpu_grads[name];
        assert_eq!(cpu.len(), gpu.len(), "{name}");
        let difference: Vec<f32> = cpu.iter().zip(gpu).map(|(a, b)| a - b).collect();
        let entry = groups.entry(group(name)).or_default();
        entry.0 += norm(&difference).powi(2);
        entry.1 += norm(cpu).powi(2);
    }
    let mut worst = (0.0f64, String::new());
    for (name, (difference, scale)) in &groups {
        assert!(*scale > 0.0, "{name}: a zero gradient on flex");
        let relative = (difference / scale).sqrt();
        if relative > worst.0 {
            worst = (relative, name.clone());
        }
    }
    println!(
        "gradients: worst relative difference {:.2e} ({}), of {} groups of {} parameters",
        worst.0,
        worst.1,
        groups.len(),
        cpu_grads.len()
    );
    assert!(worst.0 < GRADIENT_TOLERANCE, "{}: {:.2e}", worst.1, worst.0);
}

/// `aurl pretrain` of 2 epochs (9 clips at batch 4: 4 steps, a checkpoint every 2) on
/// `device`, into `run`.
fn pretrain(data: &Path, run: &Path, device: &str) -> String {
    let mut args = pretrain_args(data, run, 2);
    args.extend(["--device".into(), device.into()]);
    let out = aurl(args);
    assert!(out.status.success(), "pretrain on {device}: {}", text(&out));
    text(&out)
}

/// `b`'s loss against `a`'s, relative, printed for the record (see the module's docs).
fn print_relative(a: f64, b: f64, what: &str) {
    println!("{what}: {a} against {b} ({:.2e})", (a - b).abs() / a.abs());
}

/// `aurl pretrain` and `aurl probe` on `device`; the pretraining's first loss printed beside a
/// CPU run's.
fn pretrain_and_probe_end_to_end(device: &str) {
    let data = fixture("striking-horizontal", &format!("{device}-end-to-end"));
    let (cpu, gpu) = (
        scratch("devices", &format!("{device}-cpu-run")),
        scratch("devices", &format!("{device}-run")),
    );
    pretrain(&data, &cpu, "cpu");
    pretrain(&data, &gpu, device);
    let (cpu_losses, gpu_losses) = (losses(&cpu), losses(&gpu));
    println!("losses: cpu {cpu_losses:?}, {device} {gpu_losses:?}");
    assert_eq!(cpu_losses.len(), 4);
    assert_eq!(gpu_losses.len(), 4);
    assert!(gpu_losses.iter().all(|l| l.is_finite()), "{gpu_losses:?}");
    print_relative(
        cpu_losses[0],
        gpu_losses[0],
        &format!("step 0 on cpu and {device}"),
    );

    let probe = scratch("devices", &format!("{device}-probe"));
    let out = aurl([
        "probe",
        "--run",
        &gpu.display().to_string(),
        "--dataset",
        &data.display().to_string(),
        "--out",
        &probe.display().to_string(),
        "--batch",
        "2",
        "--epochs",
        "3",
        "--threads",
        "1",
        "--device",
        device,
    ]);
    assert!(out.status.success(), "probe on {device}: {}", text(&out));
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(probe.join("result.json")).unwrap()).unwrap();
    let mse = result["mse"].as_f64().unwrap();
    assert!(mse.is_finite() && mse >= 0.0, "{result}");
    assert!(
        probe.join("model.safetensors").is_file(),
        "no model written"
    );
}

/// The newest checkpoint removed: the run as if it had been stopped after step 2 of 4.
fn stop_after_step_2(run: &Path) {
    std::fs::remove_dir_all(run.join("checkpoints/step-00000004")).unwrap();
}

/// A run started on the CPU resumes on `device`, and the reverse: from the checkpoint of
/// step 2, keeping the steps before it, to the run's end.
fn resumes_across(device: &str) {
    let data = fixture("striking-horizontal", &format!("{device}-resume"));
    for (first, then) in [("cpu", device), (device, "cpu")] {
        let run = scratch("devices", &format!("resume-{first}-{then}"));
        pretrain(&data, &run, first);
        let uninterrupted = losses(&run);
        stop_after_step_2(&run);
        let out = pretrain(&data, &run, then);
        assert!(
            out.contains("resumed at step 2"),
            "{first} then {then}: {out}"
        );
        assert!(
            run.join("checkpoints/step-00000004").is_dir(),
            "{first} then {then}: no checkpoint at the run's end"
        );
        let resumed = losses(&run);
        assert_eq!(resumed.len(), 4, "{first} then {then}: {resumed:?}");
        assert_eq!(
            resumed[..2],
            uninterrupted[..2],
            "{first} then {then}: the steps before the checkpoint"
        );
        assert!(resumed.iter().all(|l| l.is_finite()), "{resumed:?}");
        // Step 2 starts from the same checkpoint on either device.
        print_relative(
            uninterrupted[2],
            resumed[2],
            &format!("step 2, {first} then {then}"),
        );
    }
}

#[cfg(feature = "wgpu")]
mod wgpu {
    use burn::tensor::{Device, DeviceKind};

    /// Lavapipe: wgpu's CPU adapter.
    const DEVICE: &str = "wgpu:cpu";

    #[test]
    fn a_seed_gives_the_same_weights_and_one_step_the_same_loss_and_gradients_as_flex() {
        super::same_weights_loss_and_gradients_as_flex(Device::wgpu(DeviceKind::Cpu));
    }

    #[test]
    fn pretrain_and_probe_run_end_to_end_with_the_cpu_s_losses() {
        super::pretrain_and_probe_end_to_end(DEVICE);
    }

    #[test]
    fn a_run_started_on_the_cpu_resumes_on_wgpu_and_the_reverse() {
        super::resumes_across(DEVICE);
    }
}

#[cfg(feature = "tch")]
mod tch {
    use burn::tensor::Device;

    const DEVICE: &str = "tch";

    #[test]
    #[allow(deprecated)] // burn 0.22's tch backend (see src/cli/device.rs)
    fn a_seed_gives_the_same_weights_and_one_step_the_same_loss_and_gradients_as_flex() {
        super::same_weights_loss_and_gradients_as_flex(Device::libtorch());
    }

    #[test]
    fn pretrain_and_probe_run_end_to_end_with_the_cpu_s_losses() {
        super::pretrain_and_probe_end_to_end(DEVICE);
    }

    #[test]
    fn a_run_started_on_the_cpu_resumes_on_libtorch_and_the_reverse() {
        super::resumes_across(DEVICE);
    }
}
