//! `aurl pretrain`: a self-supervised method (BYOL unless the configuration names another)
//! over a run directory. Opening a run checks its configuration and
//! data against what the directory already holds; training goes on from the newest
//! checkpoint, so that the same command after a kill continues the same run. On one thread
//! the continued run's losses equal an uninterrupted one's, bit for bit (the test kills a
//! run with SIGKILL): every random choice after the initial networks is a function of the seed,
//! the epoch and the sample, and the networks and optimiser state are checkpointed whole.
//! Everything that can refuse the data (the batch, the variant's pairs) is checked before the
//! directory is claimed, so that a first start that fails leaves nothing behind to hold the
//! next start to.

use super::{CheckpointState, DatasetRecord, RunDir, RunError, io};
use crate::dataset::{Layout, read_metadata};
use crate::features::{FeatureCache, Preset, load_or_build};
use crate::train::pretrain::{Pretrainer, StepReport};
use crate::train::views::{EPOCH_STREAM, Pool, ViewConfig, batch, pairs, view_rng};
use burn::tensor::Device;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::Instant;

use super::config::PretrainConfig;

/// One metrics line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    pub step: usize,
    pub epoch: usize,
    pub loss: f32,
    pub lr: f64,
    /// The target's decay (null for a method without a target).
    pub ema_decay: Option<f64>,
    pub samples_per_s: f64,
    /// Since this process started training.
    pub elapsed_s: f64,
}

/// Where a run stands, for a progress bar.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub step: usize,
    pub total_steps: usize,
    pub epoch: usize,
    pub loss: f32,
    pub samples_per_s: f64,
}

/// What a finished call to [`PretrainRun::train`] did.
#[derive(Clone, Debug)]
pub struct Summary {
    /// The step it resumed from (0: a fresh run).
    pub resumed_from: usize,
    /// The damaged checkpoints passed over to resume from an older one, each named with its
    /// damage.
    pub passed_over: Vec<String>,
    pub steps: usize,
    pub final_loss: Option<f32>,
    pub checkpoint: std::path::PathBuf,
}

/// A pretraining run, opened and holding its directory's lock.
pub struct PretrainRun {
    pub dir: RunDir,
    pub config: PretrainConfig,
    pub datasets: Vec<DatasetRecord>,
    caches: Vec<FeatureCache>,
    /// Per cache, each clip's action id.
    actions: Vec<Vec<usize>>,
    /// The clips pretrained on: (cache, index in it).
    clips: Vec<(usize, usize)>,
    _lock: crate::dataset::DatasetLock,
}

/// What a run draws from.
struct Plan<'a> {
    pool: Pool<'a>,
    steps_per_epoch: usize,
    keys: Vec<usize>,
}

impl PretrainRun {
    /// Opens (or starts) the run in `dir` with `config`, reading each dataset's feature cache
    /// (computing it with `jobs` workers where missing, `progress(done, total)` per episode).
    pub fn open(
        dir: RunDir,
        config: PretrainConfig,
        jobs: usize,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Self, RunError> {
        config.check().map_err(RunError::Config)?;
        let lock = dir.lock("aurl pretrain")?;
        let preset = Preset::named(&config.data.preset)?;
        let pairs_recordings = config.augment.variant.pairs_recordings();
        let mut datasets = Vec::new();
        let mut caches = Vec::new();
        let mut actions = Vec::new();
        let mut clips = Vec::new();
        for (k, path) in config.data.datasets.iter().enumerate() {
            let record = DatasetRecord::of(path)?;
            let (cache, _) = load_or_build(path, &preset, jobs, progress)?;
            let layout = Layout::new(path);
            let metadata = read_metadata(&layout)?;
            actions.push(
                cache
                    .episodes
                    .iter()
                    .map(|&e| metadata.place(e).0)
                    .collect(),
            );
            // Which recordings share an action is a label: the variants that pair them learn
            // from the train split's only, where there is a split.
            let train: Option<std::collections::HashSet<usize>> =
                match (pairs_recordings, &record.split) {
                    (true, Some(_)) => Some(
                        super::checked_split(&layout, &metadata)?
                            .train_episodes
                            .into_iter()
                            .collect(),
                    ),
                    _ => None,
                };
            clips.extend(
                cache
                    .episodes
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| train.as_ref().is_none_or(|t| t.contains(e)))
                    .map(|(i, _)| (k, i)),
            );
            datasets.push(record);
            caches.push(cache);
        }
        let run = PretrainRun {
            dir,
            config,
            datasets,
            caches,
            actions,
            clips,
            _lock: lock,
        };
        // Everything that can refuse the data is checked before the directory is claimed, so
        // that a first start that fails leaves nothing to hold the next one to.
        let plan = run.plan()?;
        pairs(
            &plan.keys,
            run.config.augment.variant,
            &mut view_rng(0, 0, EPOCH_STREAM, 0),
        )?;
        run.dir
            .claim_config_as(&run.config.to_toml(), &PretrainConfig::canonical)?;
        run.dir.claim_datasets(&run.datasets)?;
        Ok(run)
    }

    /// The pool of clips, its steps per epoch and its action keys.
    fn plan(&self) -> Result<Plan<'_>, RunError> {
        let pool = Pool::with_clips(self.caches.iter().collect(), self.clips.clone())?;
        let batch = self.config.optim.batch;
        let steps_per_epoch = pool.len() / batch;
        if steps_per_epoch == 0 {
            return Err(RunError::BatchTooLarge {
                batch,
                samples: pool.len(),
            });
        }
        // Action keys across datasets, for the variants that pair two recordings.
        let keys: Vec<usize> = (0..pool.len())
            .map(|i| {
                let (k, j) = pool.source(i);
                self.actions[k][j] * self.caches.len() + k
            })
            .collect();
        Ok(Plan {
            pool,
            steps_per_epoch,
            keys,
        })
    }

    /// Trains to the configured end from the newest checkpoint (or from fresh networks
    /// seeded by the configuration), on `device` (an autodiff device), calling `on_step` after
    /// every step. A loss that is not finite stops it with an error naming the step; the
    /// checkpoints before it stay.
    pub fn train(
        &mut self,
        device: &Device,
        on_step: &mut dyn FnMut(&Progress),
    ) -> Result<Summary, RunError> {
        let c = &self.config;
        let Plan {
            pool,
            steps_per_epoch,
            keys,
        } = self.plan()?;
        let batch_size = c.optim.batch;
        let total = steps_per_epoch * c.optim.epochs;
        // BYOL's normalisation: the whole pretraining set's statistics.
        let stats = pool.stats();
        let bands = pool.shape(0)[1];
        let crop = c.crop(bands, pool.min_frames());
        let networks = c.byol(pool.channels());
        let (schedule, decay) = (c.schedule(steps_per_epoch), c.decay(steps_per_epoch));
        let metadata = HashMap::from([("aurl.config".to_string(), c.to_toml())]);

        let (latest, passed_over) = self.dir.latest_intact_checkpoint()?;
        for damage in &passed_over {
            tracing::warn!("{damage}");
        }
        let lars = c.lars();
        let mut trainer = match &latest {
            Some((path, state)) => Pretrainer::restore(
                c.method, &networks, &lars, schedule, decay, device, path, state.step,
            )?,
            None => Pretrainer::new(c.method, &networks, &lars, schedule, decay, device, c.seed)?,
        };
        let resumed_from = trainer.steps_done();
        let kept: Vec<StepMetrics> = self
            .dir
            .read_metrics::<StepMetrics>()?
            .into_iter()
            .filter(|m| m.step < resumed_from)
            .collect();
        self.dir.rewrite_metrics(&kept)?;
        let mut metrics = self.dir.open_metrics()?;
        let mut checkpoint = latest.map(|(p, _)| p);
        let mut last: Option<StepReport> = None;
        let start = Instant::now();
        let mut epoch_plan: Option<(usize, Vec<(usize, usize)>)> = None;
        while trainer.steps_done() < total {
            let step = trainer.steps_done();
            let epoch = step / steps_per_epoch;
            if epoch_plan.as_ref().is_none_or(|(e, _)| *e != epoch) {
                let mut rng = view_rng(c.seed, epoch, EPOCH_STREAM, 0);
                let mut plan = pairs(&keys, c.augment.variant, &mut rng)?;
                plan.shuffle(&mut rng);
                epoch_plan = Some((epoch, plan));
            }
            let plan = &epoch_plan.as_ref().expect("planned above").1;
            let within = step % steps_per_epoch;
            let samples = &plan[within * batch_size..(within + 1) * batch_size];
            let views = ViewConfig {
                stats: &stats,
                crop: crop.as_ref(),
                boxes: c.augment.crop_boxes,
                seed: c.seed,
                epoch,
            };
            let t0 = Instant::now();
            let (a, b) = batch(&pool, samples, &views, device)?;
            let report = trainer.step(a, b)?;
            let rate = batch_size as f64 / t0.elapsed().as_secs_f64().max(1e-9);
            self.dir.append_metrics(
                &mut metrics,
                &StepMetrics {
                    step: report.step,
                    epoch,
                    loss: report.loss,
                    lr: report.lr,
                    ema_decay: report.decay,
                    samples_per_s: rate,
                    elapsed_s: start.elapsed().as_secs_f64(),
                },
            )?;
            on_step(&Progress {
                step: report.step + 1,
                total_steps: total,
                epoch,
                loss: report.loss,
                samples_per_s: rate,
            });
            last = Some(report);
            let done = trainer.steps_done();
            if done % c.checkpoint_every == 0 || done == total {
                metrics.sync_data().map_err(io(&self.dir.metrics()))?;
                let state = CheckpointState {
                    step: done,
                    total_steps: total,
                    loss: report.loss,
                };
                let mut meta = metadata.clone();
                meta.insert("aurl.step".into(), done.to_string());
                checkpoint = Some(self.dir.write_checkpoint(&state, |path| {
                    trainer.save(path, meta).map_err(RunError::from)
                })?);
            }
        }
        Ok(Summary {
            resumed_from,
            passed_over,
            steps: total,
            final_loss: last.map(|r| r.loss),
            checkpoint: checkpoint.ok_or(RunError::NoCheckpoint {
                path: self.dir.root().to_path_buf(),
            })?,
        })
    }
}
