//! The training side: what learns from the data side's tensors. The self-supervised methods
//! ([`method`]: BYOL, SimSiam) and BYOL's target update ([`ema`]), the optimiser they
//! pretrain with ([`lars`]) and its learning-rate schedule ([`schedule`]), and one pretraining
//! step of all of them ([`pretrain`]); actions as Table 1 scores them ([`actions`]) and its Random and Oracle rows
//! ([`baselines`]); BYOL's random resized crop ([`crop`]); checkpoints under the reference
//! model's tensor names ([`checkpoint`]); weights published by others ([`foreign`]):
//! ImageNet's for the video baseline ([`imagenet`]), data2vec's for the audio baseline
//! ([`data2vec`]); the linear probe on frozen features ([`probe`]); the
//! two views of each sample by the paper's variants, as batches ([`views`]); the video
//! baseline's features of an episode's frames ([`video`]) and the audio baseline's of its
//! clip ([`audio`]).

pub mod actions;
pub mod audio;
pub mod baselines;
pub mod batchnorm;
pub mod checkpoint;
pub mod crop;
pub mod data2vec;
pub mod digest;
pub mod ema;
pub mod foreign;
pub mod imagenet;
pub mod lars;
pub mod method;
pub mod pretrain;
pub mod probe;
pub mod run;
pub mod schedule;
pub mod supervised;
pub mod video;
pub mod views;

pub use lars::{Lars, LarsConfig};

/// The value of a one-element tensor (a loss), NaN if it has none: what training checks
/// before it applies a step.
pub(crate) fn scalar(t: &burn::tensor::Tensor<1>) -> f32 {
    t.clone()
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .unwrap_or(f32::NAN)
}
pub use schedule::WarmupCosine;

/// Rows of a (n, d) tensor.
pub(crate) fn rows(t: burn::tensor::Tensor<2>) -> Vec<Vec<f32>> {
    let d = t.dims()[1];
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("a tensor converted to f32 reads as f32")
        .chunks(d.max(1))
        .map(<[f32]>::to_vec)
        .collect()
}

/// A dataset's manifest rows by episode, for the feature extractors that read its files.
pub(crate) fn rows_by_episode(
    layout: &crate::dataset::Layout,
    metadata: &crate::dataset::Metadata,
) -> Result<std::collections::HashMap<usize, crate::dataset::Record>, run::RunError> {
    Ok(crate::dataset::read_manifest(layout, metadata)?
        .into_iter()
        .map(|r| (r.episode, r))
        .collect())
}

/// Episode `episode`'s row of `rows`, or an error naming the manifest.
pub(crate) fn row_of<'a>(
    rows: &'a std::collections::HashMap<usize, crate::dataset::Record>,
    layout: &crate::dataset::Layout,
    episode: usize,
) -> Result<&'a crate::dataset::Record, run::RunError> {
    rows.get(&episode).ok_or_else(|| run::RunError::Format {
        path: layout.manifest(),
        detail: format!("episode {episode} has no row"),
    })
}
