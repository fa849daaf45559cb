//! `aurl model summary`: the networks layer by layer (the reference model's layer names, output
//! shapes for the task's input, trainable parameters), to hold against the PyTorch reference.

use anyhow::{Result, bail};
use aurl_gym::TaskId;
use aurl_models::Representation;
use aurl_models::heads::PROJECTION;
use aurl_models::summary::{self, Row};
use aurl_models::{EncoderConfig, MlpConfig, trainable_params};
use burn::tensor::Device;
use clap::{Args, Subcommand};

#[derive(Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    command: ModelCommand,
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Layers, output shapes and parameters of the encoder, BYOL's heads and the probe's head.
    Summary {
        /// The task: its microphones are the input's channels, its action the head's outputs.
        #[arg(long, default_value_t = TaskId::Swatting)]
        task: TaskId,
        /// The stages' width multiplier (1: the paper's 64/128/256/512).
        #[arg(long, default_value_t = 1.0)]
        width: f64,
        /// The input's mel bands and frames (the paper's preset: 16 x 113 for a 4 s clip; the
        /// reference code's crop: 4 x 14).
        #[arg(long, default_value = "16x113")]
        input: String,
        /// What BYOL's projector reads: `pooled`, the 12 288 features (the reference code's,
        /// which gave the paper's numbers; the encoder's last linear layer does not train during
        /// pretraining), or `latent`, the 512-d latent.
        #[arg(long, default_value = "pooled")]
        representation: Representation,
    },
}

fn print(title: &str, rows: &[Row]) -> usize {
    println!("{title}");
    for r in rows {
        println!(
            "  {:<28} {:<22} {:>12}",
            r.name,
            format!("{:?}", r.output),
            r.params
        );
    }
    let total = rows.iter().map(|r| r.params).sum();
    println!("  {:<28} {:<22} {:>12}", "total", "", total);
    total
}

pub fn run(args: ModelArgs) -> Result<()> {
    let ModelCommand::Summary {
        task,
        width,
        input,
        representation,
    } = args.command;
    let spec = task.spec();
    if !(width.is_finite() && width > 0.0 && width <= 4.0) {
        bail!("--width {width}: more than 0, at most 4");
    }
    let (h, w) = input
        .split_once('x')
        .and_then(|(h, w)| Some((h.parse::<usize>().ok()?, w.parse::<usize>().ok()?)))
        .filter(|&(h, w)| (1..=4096).contains(&h) && (1..=65_536).contains(&w))
        .ok_or_else(|| anyhow::anyhow!("--input {input}: BANDSxFRAMES, e.g. 16x113"))?;
    let device = Device::flex();
    let mics = spec.microphones.len();
    let config = EncoderConfig {
        in_channels: mics,
        width,
    };
    let encoder = config.init(&device);
    println!(
        "{} ({} microphone{}), input ({mics}, {h}, {w}), width {width}",
        spec.name,
        mics,
        if mics == 1 { "" } else { "s" }
    );
    let mut total = print(
        "encoder (resnetish-18; the reference names it online_encoder.net)",
        &summary::encoder(&encoder, [1, mics, h, w], &device),
    );
    let hidden = aurl_models::ByolConfig {
        encoder: config.clone(),
        representation,
    }
    .hidden();
    let input = match representation {
        Representation::Pooled => config.pooled_features(),
        Representation::Latent => aurl_models::encoder::LATENT,
    };
    let projector = MlpConfig {
        input,
        hidden,
        output: PROJECTION,
    }
    .init(&device);
    let predictor = MlpConfig {
        input: PROJECTION,
        hidden,
        output: PROJECTION,
    }
    .init(&device);
    total += print(
        "BYOL projector",
        &summary::mlp("online_encoder.projector", &projector, 2, input, &device),
    );
    total += print(
        "BYOL predictor",
        &summary::mlp("online_predictor", &predictor, 2, PROJECTION, &device),
    );
    let head = burn::nn::LinearConfig::new(aurl_models::encoder::LATENT, spec.action_space.dim())
        .init(&device);
    let head_params = trainable_params(&head);
    println!(
        "probe head\n  {:<28} {:<22} {:>12}",
        "head",
        format!("[1, {}]", spec.action_space.dim()),
        head_params
    );
    println!("all: {} trainable parameters", total + head_params);
    Ok(())
}
