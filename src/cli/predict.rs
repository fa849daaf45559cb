//! `aurl predict`: the action a trained model hears in a recording, as JSON.

use anyhow::Result;
use aurl_gym::wav::read_wav;
use aurl_learn::train::run::predict::Predictor;
use burn::tensor::Device;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct PredictArgs {
    /// An evaluation directory with a model (`aurl probe`, `aurl supervised`).
    model: PathBuf,
    /// The recording: a WAV of the task's microphones.
    wav: PathBuf,
}

pub fn run(args: PredictArgs) -> Result<()> {
    let predictor = Predictor::open(&args.model, &Device::flex())?;
    let audio = read_wav(&args.wav)?;
    let p = predictor.predict(&audio)?;
    let action: serde_json::Map<String, serde_json::Value> = p
        .action
        .iter()
        .map(|(name, v)| (name.clone(), (*v).into()))
        .collect();
    let out = serde_json::json!({
        "task": p.task,
        "recording": args.wav.display().to_string(),
        "action": action,
        "normalised": p.normalised,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
