//! `aurl probe`, `aurl supervised` and `aurl baseline`: one method scored on one task's test
//! split, into a directory of its own. It holds the configuration (`config.toml`), the dataset
//! it read (`datasets.json`), each training epoch's loss (`metrics.jsonl`), the test split's
//! predictions (`predictions.csv`: one row per test episode, true and predicted actions in task
//! units and normalised), the score (`result.json`) and, for the learned methods, the model
//! (`model.safetensors`, encoder and linear head) with what `aurl predict` needs to use it
//! (`model.json`: task, preset, normalisation statistics and action range).
//!
//! Everything is as the paper's evaluation: actions min-max normalised by the train split's
//! range; inputs normalised by the train split's per-channel statistics; the error summed over
//! action dimensions, averaged over test episodes, in normalised units, after each prediction
//! is made executable (clamped into the task's space, integer dimensions rounded half-up). The
//! score is the last epoch's model, never the best on the test split (the reference code's
//! model selection on its test set is not reproduced).

use super::config::{CropSize, PretrainConfig};
use super::predictions::{PredictionRow, Predictions};
use super::{DatasetRecord, RunDir, RunError, io};
use crate::dataset::{Layout, Metadata, Split, read_manifest, read_metadata};
use crate::features::{ChannelStats, FeatureCache, Preset, load_or_build};
use crate::recording::RecordingFormat;
use crate::train::actions::{ActionScaler, mse};
use crate::train::baselines;
use crate::train::checkpoint::{self, CheckpointError};
use crate::train::pretrain::MODEL_FILE;
use crate::train::probe::{self, ProbeConfig};
use crate::train::supervised::{self, RegressionConfig, SupervisedError};
use crate::train::views::Pool;
use aurl_gym::TaskSpec;
use aurl_models::{EncoderConfig, Regressor, ResNetish18, seeded};
use burn::tensor::Device;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// The rows of Table 1 this module computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// A linear probe on a pretrained encoder's frozen latent.
    Probe,
    /// The pretrained encoder and a linear head, trained together.
    Finetune,
    /// A linear probe on a randomly initialised frozen encoder: what the architecture alone
    /// gives.
    RandomEncoder,
    /// The encoder and head from scratch.
    Supervised,
    /// The same, with BYOL's crops.
    SupAug,
    /// The paper's video baseline, "Pre. video": a linear probe on the concatenated features
    /// of each episode's stored frames through a frozen ImageNet ResNet-18 (weights the user
    /// gives).
    PreVideo,
    /// The paper's audio baseline, "Pre. audio": a linear probe on a frozen data2vec audio
    /// model's mean-pooled last hidden state of each clip, 16 kHz mono (weights the user
    /// gives).
    PreAudio,
    /// A random train action.
    Random,
    /// The train action nearest the truth.
    Oracle,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Probe => "probe",
            Method::Finetune => "finetune",
            Method::RandomEncoder => "random-encoder",
            Method::Supervised => "supervised",
            Method::SupAug => "sup-aug",
            Method::PreVideo => "pre-video",
            Method::PreAudio => "pre-audio",
            Method::Random => "random",
            Method::Oracle => "oracle",
        }
    }

    /// Whether it reads a pretraining run.
    pub fn pretrained(self) -> bool {
        matches!(self, Method::Probe | Method::Finetune)
    }

    /// Whether it trains (a network or a probe), with epochs, a batch and a rate.
    pub fn learns(self) -> bool {
        !matches!(self, Method::Random | Method::Oracle)
    }

    /// Whether it builds the AuRL encoder, of a width, on the sound (and so has a model that
    /// `aurl predict` can use).
    pub fn on_the_encoder(self) -> bool {
        self.learns() && !self.reads_weights()
    }

    /// Whether it reads a network published by others (`weights`): the pretrained baselines.
    pub fn reads_weights(self) -> bool {
        matches!(self, Method::PreVideo | Method::PreAudio)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    pub method: Method,
    pub dataset: PathBuf,
    pub preset: String,
    /// The pretraining run (probe, finetune).
    pub pretrained: Option<PathBuf>,
    /// The encoder's width where no pretraining run gives it.
    pub width: f64,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub weight_decay: f32,
    /// Seeds the fresh networks, the data order and the crops (and Random's draws).
    pub seed: u64,
    /// Sup+Aug's crop: resized back to the input's size by default, so that its train and test
    /// inputs are alike.
    pub crop_size: CropSize,
    /// Train on the recordings of only this many of the train split's unique actions, drawn
    /// by `seed` (the same ones for every method at one seed): the data-scaling figure's
    /// points. All of them when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_actions: Option<usize>,
    /// The pretrained baselines' weights: Pre. video's ImageNet ResNet-18 (torchvision's state
    /// dict, safetensors or `.pth`), Pre. audio's data2vec (a Hugging Face snapshot's
    /// directory, or its weights file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<PathBuf>,
}

impl EvalConfig {
    /// The paper's probe and baselines: Adam at lr 1e-4, weight decay 1e-4, batch 1 024.
    pub fn paper(method: Method, dataset: PathBuf, epochs: usize) -> Self {
        let p = ProbeConfig::paper(epochs);
        EvalConfig {
            method,
            dataset,
            preset: "paper".into(),
            pretrained: None,
            width: 1.0,
            epochs,
            batch: p.batch,
            lr: p.lr,
            weight_decay: p.weight_decay,
            seed: 0,
            crop_size: CropSize::SameSize,
            train_actions: None,
            weights: None,
        }
    }

    fn check(&self) -> Result<(), String> {
        if self.method.pretrained() != self.pretrained.is_some() {
            return Err(format!(
                "method {}: {}",
                self.method.name(),
                if self.method.pretrained() {
                    "give the pretraining run (--run)"
                } else {
                    "reads no pretraining run"
                }
            ));
        }
        if self.method.reads_weights() != self.weights.is_some() {
            return Err(format!(
                "method {}: {}",
                self.method.name(),
                match self.method {
                    Method::PreVideo => "give the ImageNet ResNet-18 weights (--weights FILE)",
                    Method::PreAudio => "give data2vec's weights (--weights DIR or FILE)",
                    _ => "reads no published network's weights",
                }
            ));
        }
        if self.method.learns() {
            if self.epochs == 0 || self.batch < 2 {
                return Err("epochs: at least 1; batch: at least 2".into());
            }
            if !(self.lr.is_finite() && self.lr > 0.0 && self.weight_decay.is_finite()) {
                return Err("lr: a positive number; weight_decay: a number".into());
            }
            if !(self.width.is_finite() && self.width > 0.0 && self.width <= 4.0) {
                return Err("width: in (0, 4]".into());
            }
        }
        Ok(())
    }
}

/// What `model.json` holds: how to turn a recording into the model's input and its output
/// into an action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    pub task: String,
    /// The recordings the model was trained on (absent from cards written before it was
    /// recorded: their dataset's 44.1 kHz, the task's microphones and clip length).
    #[serde(default)]
    pub recording: Option<RecordingFormat>,
    pub preset: String,
    pub encoder: EncoderConfig,
    pub stats: ChannelStats,
    pub scaler: ActionScaler,
    pub method: Method,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalResult {
    pub method: Method,
    pub task: String,
    /// the paper's error on the test split, normalised units.
    pub mse: f64,
    pub test_episodes: usize,
    pub train_episodes: usize,
    /// The pretraining checkpoint read, and its step.
    pub checkpoint: Option<String>,
    pub checkpoint_step: Option<usize>,
    pub final_train_loss: Option<f32>,
    pub seconds: f64,
}

/// One epoch's line of `metrics.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    pub epoch: usize,
    pub loss: f32,
}

/// Mixed into the seed of the train subset's draw, so that it is not the stream the same
/// seed gives the networks' initialisation or Random's draws.
const TRAIN_SUBSET_STREAM: u64 = 0x7472_6169_6e73_6574;

/// A task's dataset, its split and its actions, as every method reads them.
pub struct TaskData {
    pub spec: TaskSpec,
    pub metadata: Metadata,
    pub split: Split,
    pub cache: FeatureCache,
    /// By cache index, the episode's action (task units).
    pub actions: Vec<Vec<f64>>,
    pub train: Vec<usize>,
    pub test: Vec<usize>,
}

impl TaskData {
    /// Keeps, of the train split, the recordings of `n` of its unique actions, drawn by
    /// `seed` (every repeat of each kept action). The draw depends only on the split and the
    /// seed, so every method at one seed trains on the same recordings, and the `n` kept at
    /// one size are the first `n` of the same shuffled order as at every other size: a larger
    /// subset contains the smaller ones.
    pub fn keep_train_actions(&mut self, n: usize, seed: u64) -> Result<(), RunError> {
        let available = self.split.train_actions.len();
        if n == 0 || n > available {
            return Err(RunError::Config(format!(
                "train_actions {n}: the train split has {available} unique actions (give 1 to {available})"
            )));
        }
        let mut order = self.split.train_actions.clone();
        order.sort_unstable();
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ TRAIN_SUBSET_STREAM));
        let kept: BTreeSet<usize> = order[..n].iter().copied().collect();
        let (cache, metadata) = (&self.cache, &self.metadata);
        self.train
            .retain(|&i| kept.contains(&metadata.place(cache.episodes[i]).0));
        Ok(())
    }

    pub fn load(
        dir: &Path,
        preset: &Preset,
        jobs: usize,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Self, RunError> {
        let layout = Layout::new(dir);
        let metadata = read_metadata(&layout)?;
        let spec = metadata.spec().map_err(|detail| RunError::Format {
            path: layout.metadata().to_path_buf(),
            detail,
        })?;
        if !layout.split().exists() {
            return Err(RunError::Format {
                path: layout.split().to_path_buf(),
                detail: "no split: make one with `aurl dataset split`".into(),
            });
        }
        let split = super::checked_split(&layout, &metadata)?;
        let (cache, _) = load_or_build(dir, preset, jobs, progress)?;
        let records: HashMap<usize, Vec<f64>> = read_manifest(&layout, &metadata)?
            .into_iter()
            .map(|r| (r.episode, r.action))
            .collect();
        let actions = cache
            .episodes
            .iter()
            .map(|e| {
                records.get(e).cloned().ok_or_else(|| RunError::Format {
                    path: layout.manifest().to_path_buf(),
                    detail: format!("episode {e} has features but no manifest row"),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let index: HashMap<usize, usize> = cache
            .episodes
            .iter()
            .enumerate()
            .map(|(i, &e)| (e, i))
            .collect();
        let side = |episodes: &[usize]| -> Result<Vec<usize>, RunError> {
            episodes
                .iter()
                .map(|e| {
                    index.get(e).copied().ok_or_else(|| RunError::Format {
                        path: layout.split().to_path_buf(),
                        detail: format!("episode {e} of the split has no features"),
                    })
                })
                .collect()
        };
        let (train, test) = (side(&split.train_episodes)?, side(&split.test_episodes)?);
        Ok(TaskData {
            spec,
            metadata,
            split,
            cache,
            actions,
            train,
            test,
        })
    }
}

/// The encoder of a pretraining run's newest checkpoint, its configuration and the checkpoint.
pub fn pretrained_encoder(
    run: &Path,
    device: &Device,
) -> Result<(ResNetish18, PretrainConfig, PathBuf, usize), RunError> {
    let dir = RunDir::new(run);
    let path = dir.config();
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    let config = PretrainConfig::from_toml(&text).map_err(|detail| RunError::Format {
        path: path.to_path_buf(),
        detail,
    })?;
    // An evaluation reads the run's newest checkpoint or none: falling back past a damaged
    // one, right for a resume, would score an older encoder as the run's.
    let (latest, passed_over) = dir.latest_intact_checkpoint()?;
    if let Some(damage) = passed_over.first() {
        return Err(RunError::Format {
            path: run.to_path_buf(),
            detail: format!(
                "its newest checkpoint is damaged ({damage}); resume the pretraining (aurl pretrain --run {}) to make it again",
                run.display()
            ),
        });
    }
    let (folder, state) = latest.ok_or(RunError::NoCheckpoint {
        path: run.to_path_buf(),
    })?;
    if state.step < state.total_steps {
        tracing::warn!(
            "{}: the pretraining stopped at step {} of {}; using that checkpoint",
            run.display(),
            state.step,
            state.total_steps
        );
    }
    // The microphones the encoder was built for: its first convolution's inputs.
    let file = folder.join(MODEL_FILE);
    let channels = checkpoint_channels(&file)?;
    // The online network holds the encoder in every method's checkpoint.
    let networks = config.byol(channels);
    let (online, _) = checkpoint::load_online(&file, networks.init_online(device))?;
    Ok((online.encoder, config, file, state.step))
}

/// The input channels of a pretraining checkpoint's encoder.
fn checkpoint_channels(path: &Path) -> Result<usize, RunError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let file = safetensors::SafeTensors::deserialize(&bytes).map_err(|e| RunError::Format {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })?;
    let name = "online_encoder.net.conv1.weight";
    let shape = file
        .tensor(name)
        .map_err(|_| CheckpointError::Missing {
            path: path.to_path_buf(),
            name: name.into(),
        })?
        .shape()
        .to_vec();
    Ok(shape.get(1).copied().unwrap_or(0))
}

/// Runs `config` into `dir`: trains (if the method learns), predicts the test split, scores
/// and writes everything. `on_epoch(epoch, loss)` after each training epoch.
pub fn evaluate(
    dir: RunDir,
    config: &EvalConfig,
    jobs: usize,
    device: &Device,
    on_epoch: &mut dyn FnMut(usize, f32),
) -> Result<EvalResult, RunError> {
    let start = std::time::Instant::now();
    config.check().map_err(RunError::Config)?;
    let _lock = dir.lock(&format!("aurl {}", config.method.name()))?;
    let preset = Preset::named(&config.preset)?;
    // A pretrained encoder was trained on features of one preset: the probe must read the same.
    let pretrained = match &config.pretrained {
        Some(run) => {
            let (encoder, pre, file, step) = pretrained_encoder(run, device)?;
            if pre.data.preset != config.preset {
                return Err(RunError::Config(format!(
                    "{} was pretrained on features of preset {}, and this evaluation reads {}: give --preset {}",
                    run.display(),
                    pre.data.preset,
                    config.preset,
                    pre.data.preset
                )));
            }
            Some((encoder, pre, file, step))
        }
        None => None,
    };
    let text = toml::to_string_pretty(config).expect("configurations serialise");
    let record = DatasetRecord::of(&config.dataset)?;
    let mut data = TaskData::load(&config.dataset, &preset, jobs, &|_, _| {})?;
    // The actions' units are the whole train split's range, also where training keeps only a
    // subset of it (the data-scaling points): every point of the figure, and Table 1, is then
    // an error in the same units, and a smaller subset does not stretch them.
    let split_train_actions: Vec<Vec<f64>> = data
        .train
        .iter()
        .map(|&i| data.actions[i].clone())
        .collect();
    if let Some(n) = config.train_actions {
        data.keep_train_actions(n, config.seed)?;
    }
    // What can refuse the data is checked before the directory is claimed, so that a first
    // start that fails leaves nothing to hold the next one to.
    let trains_encoder = matches!(
        config.method,
        Method::Finetune | Method::Supervised | Method::SupAug
    );
    if trains_encoder && (config.batch > data.train.len() || data.train.len() < 2) {
        return Err(SupervisedError::BatchTooLarge {
            batch: config.batch,
            samples: data.train.len(),
        }
        .into());
    }
    if data.test.is_empty() || data.train.is_empty() {
        return Err(RunError::Format {
            path: config.dataset.to_path_buf(),
            detail: "a split with no train or no test episodes".into(),
        });
    }
    // Pre. video's network and frames, before the directory is claimed.
    let video = match (&config.weights, config.method) {
        (Some(weights), Method::PreVideo) => Some(crate::train::video::VideoFeatures::open(
            weights,
            &config.dataset,
            &data.metadata,
            device,
        )?),
        _ => None,
    };
    let audio = match (&config.weights, config.method) {
        (Some(weights), Method::PreAudio) => Some(crate::train::audio::AudioFeatures::open(
            weights,
            &config.dataset,
            &data.metadata,
            device,
        )?),
        _ => None,
    };
    dir.claim_config(&text)?;
    dir.claim_datasets(std::slice::from_ref(&record))?;

    // A pretrained encoder keeps its inputs (two for the `all` variant's, which a
    // one-microphone task's clips are widened to); a fresh one takes the task's.
    let encoder_config = match &pretrained {
        Some((encoder, pre, _, _)) => EncoderConfig {
            in_channels: encoder_channels(encoder).unwrap_or(data.cache.shape[1]),
            width: pre.model.width,
        },
        None => EncoderConfig {
            in_channels: data.cache.shape[1],
            width: config.width,
        },
    };
    let (checkpoint, checkpoint_step) = match &pretrained {
        Some((_, _, file, step)) => (Some(file.display().to_string()), Some(*step)),
        None => (None, None),
    };
    let pool = Pool::new(vec![&data.cache])?.widened_to(encoder_config.in_channels)?;
    // The probe's statistics: the train split's.
    let stats = Pool::with_clips(
        vec![&data.cache],
        data.train.iter().map(|&i| (0, i)).collect(),
    )?
    .widened_to(encoder_config.in_channels)?
    .stats();
    let train_actions: Vec<Vec<f64>> = data
        .train
        .iter()
        .map(|&i| data.actions[i].clone())
        .collect();
    let test_actions: Vec<Vec<f64>> = data.test.iter().map(|&i| data.actions[i].clone()).collect();
    let scaler = ActionScaler::fit(&split_train_actions)?;
    let targets: Vec<Vec<f32>> = train_actions
        .iter()
        .map(|a| scaler.normalise(a).into_iter().map(|v| v as f32).collect())
        .collect();
    let regression = RegressionConfig {
        lr: config.lr,
        weight_decay: config.weight_decay,
        batch: config.batch,
        epochs: config.epochs,
        seed: config.seed,
    };
    let mut curve = Vec::new();
    let mut on = |epoch: usize, loss: f32| {
        curve.push(EpochMetrics { epoch, loss });
        on_epoch(epoch, loss);
    };
    let dim = scaler.dim();
    // Predictions in normalised units (before they are made executable), and the model.
    let (predicted, model): (Vec<Vec<f64>>, Option<Regressor>) = match config.method {
        Method::Random | Method::Oracle => {
            let chosen = if config.method == Method::Random {
                baselines::random(&train_actions, test_actions.len(), config.seed)
            } else {
                baselines::oracle(&train_actions, &test_actions, &scaler)
            };
            (chosen.iter().map(|a| scaler.normalise(a)).collect(), None)
        }
        Method::Probe | Method::RandomEncoder => {
            let encoder = match pretrained {
                Some((encoder, ..)) => encoder,
                None => seeded(device, config.seed, |host| encoder_config.init(host)),
            };
            let batch = config.batch;
            let encoder = crate::train::batchnorm::recalibrate(
                encoder,
                &pool,
                &data.train,
                &stats,
                batch,
                device,
            )?;
            let train_x = supervised::latents(&encoder, &pool, &data.train, &stats, batch, device)?;
            let test_x = supervised::latents(&encoder, &pool, &data.test, &stats, batch, device)?;
            let (head, predicted) = probe_on(&train_x, &targets, &test_x, config, device, &mut on)?;
            (predicted, Some(Regressor { encoder, head }))
        }
        Method::PreVideo | Method::PreAudio => {
            let episodes = |indices: &[usize]| -> Vec<usize> {
                indices.iter().map(|&i| data.cache.episodes[i]).collect()
            };
            let features = |indices: &[usize]| match (&video, &audio) {
                (Some(video), _) => video.features(&episodes(indices), device),
                (_, Some(audio)) => audio.features(&episodes(indices), device),
                _ => unreachable!("the method's network was opened above"),
            };
            let (train_x, test_x) = (features(&data.train)?, features(&data.test)?);
            // The probe alone is learned: no model on the sound to save.
            let (_, predicted) = probe_on(&train_x, &targets, &test_x, config, device, &mut on)?;
            (predicted, None)
        }
        Method::Finetune | Method::Supervised | Method::SupAug => {
            let mut model = seeded(device, config.seed, |host| {
                Regressor::init(&encoder_config, dim, host)
            });
            if let Some((encoder, ..)) = pretrained {
                model.encoder = encoder;
            }
            let [_, _, bands, frames] = data.cache.shape;
            let crop =
                (config.method == Method::SupAug).then(|| config.crop_size.config(bands, frames));
            let (model, _) = supervised::fit(
                model,
                &pool,
                &data.train,
                &targets,
                &stats,
                crop.as_ref(),
                &regression,
                device,
                &mut on,
            )?;
            let predicted =
                supervised::predict(&model, &pool, &data.test, &stats, config.batch, device)?;
            (predicted, Some(model))
        }
    };
    dir.rewrite_metrics(&curve)?;
    let space = &data.spec.action_space;
    let executable: Vec<Vec<f64>> = predicted
        .iter()
        .map(|p| scaler.executable(space, p))
        .collect();
    let truth: Vec<Vec<f64>> = test_actions.iter().map(|a| scaler.normalise(a)).collect();
    let scored: Vec<Vec<f64>> = executable.iter().map(|a| scaler.normalise(a)).collect();
    let error = mse(&truth, &scored)?;
    // The digests of an earlier evaluation into this directory go first: until the new ones
    // are recorded, its files are unverified rather than taken for damaged.
    let digests = dir.root().join(crate::train::digest::DIGESTS_FILE);
    match std::fs::remove_file(&digests) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(&digests)(e)),
        _ => {}
    }
    let path = dir.root().join("predictions.csv");
    let rows = data
        .test
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let episode = data.cache.episodes[i];
            let (action_id, repeat) = data.metadata.place(episode);
            PredictionRow {
                episode,
                action_id,
                repeat,
                truth: test_actions[k].clone(),
                predicted: executable[k].clone(),
                truth_normalised: truth[k].clone(),
                predicted_normalised: scored[k].clone(),
                squared_error: truth[k]
                    .iter()
                    .zip(&scored[k])
                    .map(|(a, b)| (a - b).powi(2))
                    .sum(),
            }
        })
        .collect();
    let csv = Predictions {
        names: data.spec.action_space.names.clone(),
        rows,
    }
    .to_csv();
    aurl_gym::wav::write_atomic(&path, csv.as_bytes()).map_err(io(&path))?;
    if let Some(model) = &model {
        let card = ModelCard {
            task: data.spec.name.to_string(),
            recording: Some(RecordingFormat::from(&data.metadata)),
            preset: config.preset.clone(),
            encoder: encoder_config.clone(),
            stats: stats.clone(),
            scaler: scaler.clone(),
            method: config.method,
        };
        let card_text = serde_json::to_string_pretty(&card).expect("cards serialise");
        let meta = HashMap::from([("aurl.model".to_string(), card_text.clone())]);
        checkpoint::save_regressor(&dir.root().join(MODEL_FILE), model, meta)?;
        let path = dir.root().join("model.json");
        aurl_gym::wav::write_atomic(&path, card_text.as_bytes()).map_err(io(&path))?;
    }
    let result = EvalResult {
        method: config.method,
        task: data.spec.name.to_string(),
        mse: error,
        test_episodes: data.test.len(),
        train_episodes: data.train.len(),
        checkpoint,
        checkpoint_step,
        final_train_loss: curve.last().map(|m| m.loss),
        seconds: start.elapsed().as_secs_f64(),
    };
    let path = dir.root().join("result.json");
    let text = serde_json::to_string_pretty(&result).expect("results serialise");
    aurl_gym::wav::write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
    let mut written = vec!["predictions.csv", "result.json"];
    if model.is_some() {
        written.extend([MODEL_FILE, "model.json"]);
    }
    crate::train::digest::record(dir.root(), &written)?;
    Ok(result)
}

/// The paper's linear probe fitted on the rows `train_x` to `targets`, reporting each epoch's
/// loss to `on`, and its predictions for the rows `test_x`.
fn probe_on(
    train_x: &[Vec<f32>],
    targets: &[Vec<f32>],
    test_x: &[Vec<f32>],
    config: &EvalConfig,
    device: &Device,
    on: &mut dyn FnMut(usize, f32),
) -> Result<(burn::nn::Linear, Vec<Vec<f64>>), RunError> {
    let probe_config = ProbeConfig {
        lr: config.lr,
        weight_decay: config.weight_decay,
        batch: config.batch,
        epochs: config.epochs,
        seed: config.seed,
    };
    let (head, losses) = probe::fit(train_x, targets, &probe_config, device)?;
    for (epoch, loss) in losses.into_iter().enumerate() {
        on(epoch, loss);
    }
    let predicted = probe::predict(&head, test_x, device)?;
    Ok((head, predicted))
}

/// The encoder's input channels, from its first convolution's weight.
fn encoder_channels(encoder: &ResNetish18) -> Option<usize> {
    encoder.conv1.weight.val().dims().get(1).copied()
}
