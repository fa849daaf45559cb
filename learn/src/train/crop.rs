//! BYOL's augmentation on spectrograms: a random resized crop, as torchvision's
//! `RandomResizedCrop` draws it (ten tries at an area of `scale` of the whole and an aspect
//! ratio log-uniform in `ratio`, else the whole spectrogram clamped to the ratio's range), then
//! bilinear resampling of the box to the output size as PyTorch's `interpolate(mode="bilinear",
//! align_corners=False)` computes it, without antialiasing. The reference code crops to
//! (bands / 4, frames / 8); torchvision's default resizes back to the input's size. On the
//! paper's 16 x 113 spectrograms the ratio range admits boxes of at most 19 % of the area, so
//! about 44 % of the draws fall back to the central 16 x 21 box (tested; 0.438 in 200 000
//! draws of an independent Python rendering of torchvision's rule). Each sample
//! takes its own seeded generator, so that a batch is the same whatever thread builds it.
//!
//! On plain `f32` arrays of (channels, bands, frames), before they become tensors: the data
//! side prepares batches, the training side only consumes them.

use rand::{Rng, RngExt};

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CropConfig {
    /// The box's area, as a fraction of the whole.
    pub scale: (f64, f64),
    /// The box's width over its height.
    pub ratio: (f64, f64),
    /// The output's (bands, frames).
    pub output: [usize; 2],
}

impl CropConfig {
    /// The reference code's: scale (0.08, 1), ratio (3/4, 4/3), to (bands / 4, frames / 8).
    pub fn reference(bands: usize, frames: usize) -> Self {
        CropConfig {
            scale: (0.08, 1.0),
            ratio: (0.75, 4.0 / 3.0),
            output: [(bands / 4).max(1), (frames / 8).max(1)],
        }
    }

    /// torchvision's default: the same box, resized back to the input's size.
    pub fn same_size(bands: usize, frames: usize) -> Self {
        CropConfig {
            output: [bands, frames],
            ..Self::reference(bands, frames)
        }
    }
}

/// A box of the input: its top-left corner and size, in bands and frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CropBox {
    pub top: usize,
    pub left: usize,
    pub height: usize,
    pub width: usize,
}

/// torchvision's `RandomResizedCrop.get_params` for an input of `height` x `width`.
pub fn sample_box<R: Rng + ?Sized>(
    height: usize,
    width: usize,
    config: &CropConfig,
    rng: &mut R,
) -> CropBox {
    let area = (height * width) as f64;
    let (log_lo, log_hi) = (config.ratio.0.ln(), config.ratio.1.ln());
    for _ in 0..10 {
        let target = area * rng.random_range(config.scale.0..=config.scale.1);
        let aspect = rng.random_range(log_lo..=log_hi).exp();
        let w = (target * aspect).sqrt().round() as usize;
        let h = (target / aspect).sqrt().round() as usize;
        if 0 < w && w <= width && 0 < h && h <= height {
            return CropBox {
                top: rng.random_range(0..=height - h),
                left: rng.random_range(0..=width - w),
                height: h,
                width: w,
            };
        }
    }
    // The whole input, clamped to the ratio's range, centred.
    let in_ratio = width as f64 / height as f64;
    let (w, h) = if in_ratio < config.ratio.0 {
        (
            width,
            ((width as f64 / config.ratio.0).round() as usize).max(1),
        )
    } else if in_ratio > config.ratio.1 {
        (
            ((height as f64 * config.ratio.1).round() as usize).max(1),
            height,
        )
    } else {
        (width, height)
    };
    CropBox {
        top: (height - h.min(height)) / 2,
        left: (width - w.min(width)) / 2,
        height: h.min(height),
        width: w.min(width),
    }
}

/// Where output index `o` of `out` samples an input of `size` (PyTorch's half-pixel rule,
/// `align_corners=False`, clamped at 0): the two neighbours and the second's weight. In
/// `f32`, as PyTorch computes it for `f32` images: in `f64` the weights differ from its by up
/// to a few parts in a million at the far end of an upsampled row.
fn source(o: usize, out: usize, size: usize) -> (usize, usize, f32) {
    let scale = size as f32 / out as f32;
    let x = (scale * (o as f32 + 0.5) - 0.5).max(0.0);
    let i0 = (x.floor() as usize).min(size - 1);
    let i1 = (i0 + 1).min(size - 1);
    (i0, i1, (x - i0 as f32).clamp(0.0, 1.0))
}

/// The box of `input` ((channels, height, width), row-major) resampled bilinearly to
/// `output`.
pub fn resize_box(input: &[f32], shape: [usize; 3], crop: CropBox, output: [usize; 2]) -> Vec<f32> {
    let [channels, height, width] = shape;
    debug_assert_eq!(input.len(), channels * height * width);
    let [oh, ow] = output;
    let rows: Vec<_> = (0..oh).map(|y| source(y, oh, crop.height)).collect();
    let cols: Vec<_> = (0..ow).map(|x| source(x, ow, crop.width)).collect();
    let mut out = Vec::with_capacity(channels * oh * ow);
    for c in 0..channels {
        let at = |y: usize, x: usize| input[(c * height + crop.top + y) * width + crop.left + x];
        for &(y0, y1, fy) in &rows {
            for &(x0, x1, fx) in &cols {
                let top = at(y0, x0) * (1.0 - fx) + at(y0, x1) * fx;
                let bottom = at(y1, x0) * (1.0 - fx) + at(y1, x1) * fx;
                out.push(top * (1.0 - fy) + bottom * fy);
            }
        }
    }
    out
}

/// A random resized crop of `input` ((channels, bands, frames)).
pub fn random_resized_crop<R: Rng + ?Sized>(
    input: &[f32],
    shape: [usize; 3],
    config: &CropConfig,
    rng: &mut R,
) -> Vec<f32> {
    let crop = sample_box(shape[1], shape[2], config, rng);
    resize_box(input, shape, crop, config.output)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn boxes_stay_inside_and_follow_the_scale_and_ratio() {
        let config = CropConfig::reference(16, 113);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // A 16 x 113 spectrogram (ratio 7) fits a 3/4 ... 4/3 box of at most 16 x 21, 19 % of
        // its area: all ten tries fail in about 44 % of the draws, and the fallback takes the
        // central 16 x 21 box.
        let fallback = CropBox {
            top: 0,
            left: (113 - 21) / 2,
            height: 16,
            width: 21,
        };
        let mut fallbacks = 0;
        for _ in 0..5000 {
            let b = sample_box(16, 113, &config, &mut rng);
            assert!(b.height >= 1 && b.width >= 1);
            assert!(b.top + b.height <= 16 && b.left + b.width <= 113, "{b:?}");
            if b == fallback {
                fallbacks += 1;
                continue;
            }
            // Rounding moves area and ratio a little on a 16-band input.
            let area = (b.height * b.width) as f64 / (16.0 * 113.0);
            let ratio = b.width as f64 / b.height as f64;
            assert!((0.07..=0.2).contains(&area), "{b:?}: {area}");
            assert!((0.7..=1.45).contains(&ratio), "{b:?}: {ratio}");
        }
        let share = fallbacks as f64 / 5000.0;
        println!("fallbacks: {share:.3} of 5000 draws");
        assert!((0.38..0.50).contains(&share), "{share}");
    }

    #[test]
    fn the_same_seed_gives_the_same_crop_and_the_output_has_its_size() {
        let input: Vec<f32> = (0..2 * 16 * 113).map(|i| i as f32).collect();
        let config = CropConfig::reference(16, 113);
        let crop = |seed| {
            random_resized_crop(
                &input,
                [2, 16, 113],
                &config,
                &mut ChaCha8Rng::seed_from_u64(seed),
            )
        };
        assert_eq!(crop(5), crop(5));
        let distinct: std::collections::HashSet<Vec<u32>> = (0..20)
            .map(|s| crop(s).iter().map(|x| x.to_bits()).collect())
            .collect();
        // Those that did not fall back differ.
        assert!(
            distinct.len() > 5,
            "{} distinct crops of 20",
            distinct.len()
        );
        assert_eq!(crop(5).len(), 2 * 4 * 14);
    }

    /// Bilinear resampling is exact on a linear function: each output sample is the function
    /// at PyTorch's half-pixel source coordinate (clamped to the edge).
    #[test]
    fn bilinear_resampling_is_exact_on_a_plane() {
        let (h, w) = (10, 30);
        let f = |y: f64, x: f64| (2.0 * y + 0.5 * x + 1.0) as f32;
        let input: Vec<f32> = (0..h)
            .flat_map(|y| (0..w).map(move |x| f(y as f64, x as f64)))
            .collect();
        let crop = CropBox {
            top: 2,
            left: 5,
            height: 6,
            width: 20,
        };
        let out = resize_box(&input, [1, h, w], crop, [4, 7]);
        for oy in 0..4 {
            for ox in 0..7 {
                let clamp = |s: f64| s.clamp(0.0, f64::INFINITY);
                let sy = clamp((oy as f64 + 0.5) * 6.0 / 4.0 - 0.5).min(5.0);
                let sx = clamp((ox as f64 + 0.5) * 20.0 / 7.0 - 0.5).min(19.0);
                let want = f(2.0 + sy, 5.0 + sx);
                let got = out[oy * 7 + ox];
                assert!(
                    (got - want).abs() < 1e-4,
                    "({oy}, {ox}): {got} against {want}"
                );
            }
        }
        // The whole input at its own size is itself.
        let whole = CropBox {
            top: 0,
            left: 0,
            height: h,
            width: w,
        };
        assert_eq!(resize_box(&input, [1, h, w], whole, [h, w]), input);
    }
}
