//! PNG plots (plotters, with an embedded font so that no system font library is needed): audio
//! (per channel, the waveform and a spectrogram), loss curves, the data-scaling figure,
//! Tables 1 and 2 as bar charts, and histograms of a figure over two datasets.

use anyhow::{Result, anyhow};
use aurl_gym::Audio;
use aurl_learn::features::{Normalization, Stft, StftConfig};
use aurl_learn::train::run::RunDir;
use aurl_learn::train::run::evaluate::EpochMetrics;
use aurl_learn::train::run::pretrain::StepMetrics;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;
use std::sync::Once;

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");
/// Spectrogram window and hop, samples.
const WINDOW: usize = 1024;
const HOP: usize = 256;
/// The spectrogram's colour scale spans this many dB below its peak.
const RANGE_DB: f32 = 90.0;

/// Writes the drawn image to its file, the error naming the file.
fn written(root: &DrawingArea<BitMapBackend, plotters::coord::Shift>, path: &Path) -> Result<()> {
    root.present()
        .map_err(|e| anyhow!("{}: {e}", path.display()))
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is embedded and known good: failing here is a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the embedded font does not load"));
    });
}

/// Power spectrogram in dB, frames x (WINDOW / 2 + 1) bins: the features' STFT (Hann window,
/// centred frames), one definition for what is plotted and what is learned from.
fn spectrogram(signal: &[f32]) -> Vec<Vec<f32>> {
    let stft = Stft::new(StftConfig {
        n_fft: WINDOW,
        win_length: WINDOW,
        hop: HOP,
        center: true,
        normalization: Normalization::None,
        power: 2.0,
    });
    let mut frames = Vec::new();
    if stft.accepts(signal.len()) {
        stft.for_each_frame(signal, |_, power| {
            frames.push(
                power
                    .iter()
                    .map(|p| (10.0 * (p + 1e-20).log10()) as f32)
                    .collect(),
            );
        });
    }
    frames
}

/// Writes `path`: one row per channel, its waveform above its spectrogram.
pub fn plot_audio(path: &Path, audio: &Audio, title: &str) -> Result<()> {
    register_font();
    let channels = audio.channels.len();
    let (width, row) = (1400u32, 560u32);
    let root = BitMapBackend::new(path, (width, row * channels as u32 + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", fitted_size(&root, title, 20)))?;
    let rows = root.split_evenly((channels, 1));
    let fs = f64::from(audio.sample_rate);
    let seconds = audio.len() as f64 / fs;
    for ((area, signal), name) in rows.iter().zip(&audio.channels).zip(&audio.channel_names) {
        let (wave_area, spec_area) = area.split_vertically(row as f64 * 0.4);
        let (waveform, spectrogram_title) = (
            format!("{name}: waveform"),
            format!("{name}: spectrogram (dB)"),
        );
        let mut wave = ChartBuilder::on(&wave_area)
            .caption(
                &waveform,
                ("sans-serif", fitted_size(&wave_area, &waveform, 16)),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..seconds, -1.0f64..1.0)?;
        wave.configure_mesh()
            .x_desc("s")
            .y_desc("full scale")
            .light_line_style(WHITE)
            .draw()?;
        // At most two points per pixel column: the column's minimum and maximum.
        let columns = (width as usize).min(signal.len().max(1));
        let per = signal.len().div_ceil(columns).max(1);
        let envelope = signal.chunks(per).enumerate().flat_map(|(k, c)| {
            let t = (k * per) as f64 / fs;
            let (lo, hi) = c
                .iter()
                .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            [(t, f64::from(lo)), (t, f64::from(hi))]
        });
        wave.draw_series(LineSeries::new(envelope, BLUE.stroke_width(1)))?;

        let frames = spectrogram(signal);
        let bins = WINDOW / 2 + 1;
        let nyquist = fs / 2.0;
        let mut spec = ChartBuilder::on(&spec_area)
            .caption(
                &spectrogram_title,
                (
                    "sans-serif",
                    fitted_size(&spec_area, &spectrogram_title, 16),
                ),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..seconds, 0.0..nyquist / 1000.0)?;
        spec.configure_mesh()
            .x_desc("s")
            .y_desc("kHz")
            .disable_mesh()
            .draw()?;
        let top = frames.iter().flatten().fold(f32::MIN, |m, &v| m.max(v));
        let frame_s = HOP as f64 / fs;
        let bin_khz = nyquist / 1000.0 / (bins - 1) as f64;
        // Two bins a cell keeps the rectangle count near the plot's pixel count.
        let cells = frames.iter().enumerate().flat_map(|(k, frame)| {
            frame.chunks(2).enumerate().map(move |(b, pair)| {
                let value = pair.iter().fold(f32::MIN, |m, &v| m.max(v));
                let level = ((value - top + RANGE_DB) / RANGE_DB).clamp(0.0, 1.0);
                let (t0, f0) = (k as f64 * frame_s, (2 * b) as f64 * bin_khz);
                Rectangle::new(
                    [(t0, f0), (t0 + frame_s, f0 + 2.0 * bin_khz)],
                    ViridisRGB.get_color(level).filled(),
                )
            })
        });
        spec.draw_series(cells)?;
    }
    written(&root, path)
}

/// A training curve: `points` (step, loss), on a log scale where every loss is positive (BYOL's
/// loss falls by orders of magnitude), else linear.
pub fn plot_loss(path: &Path, title: &str, x_label: &str, points: &[(f64, f64)]) -> Result<()> {
    register_font();
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let root = BitMapBackend::new(path, (1000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let x_max = finite.iter().map(|p| p.0).fold(1.0f64, f64::max);
    let (lo, hi) = finite.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p.1), hi.max(p.1))
    });
    let (lo, hi) = if finite.is_empty() {
        (0.1, 1.0)
    } else {
        (lo, hi)
    };
    let mut builder = ChartBuilder::on(&root);
    let chart = builder
        .caption(title, ("sans-serif", fitted_size(&root, title, 20)))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70);
    if lo > 0.0 {
        let mut c = chart.build_cartesian_2d(0.0..x_max, (lo * 0.9..hi * 1.1).log_scale())?;
        c.configure_mesh().x_desc(x_label).y_desc("loss").draw()?;
        c.draw_series(LineSeries::new(finite, BLUE.stroke_width(1)))?;
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-6);
        let mut c = chart.build_cartesian_2d(0.0..x_max, lo - pad..hi + pad)?;
        c.configure_mesh().x_desc(x_label).y_desc("loss").draw()?;
        c.draw_series(LineSeries::new(finite, BLUE.stroke_width(1)))?;
    }
    written(&root, path)
}

/// Bins of a histogram.
const HISTOGRAM_BINS: usize = 24;

/// Overlaid histograms of one figure over several sets of values (two datasets' clips, say),
/// each set's counts as a fraction of its size so that sets of other sizes compare; the bins
/// span every set's finite values.
pub fn plot_histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    sets: &[(&str, &[f64])],
) -> Result<()> {
    register_font();
    let finite = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect::<Vec<f64>>()
    };
    let all: Vec<f64> = sets.iter().flat_map(|(_, v)| finite(v)).collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if all.is_empty() {
        (0.0, 1.0)
    } else if hi - lo < 1e-12 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    };
    let width = (hi - lo) / HISTOGRAM_BINS as f64;
    let fractions: Vec<Vec<f64>> = sets
        .iter()
        .map(|(_, v)| {
            let v = finite(v);
            let mut counts = [0.0; HISTOGRAM_BINS];
            for x in &v {
                let bin = (((x - lo) / width) as usize).min(HISTOGRAM_BINS - 1);
                counts[bin] += 1.0;
            }
            counts.iter().map(|c| c / v.len().max(1) as f64).collect()
        })
        .collect();
    let top = fractions
        .iter()
        .flatten()
        .copied()
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let root = BitMapBackend::new(path, (640, 360)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", fitted_size(&root, title, 16)))
        .margin(10)
        .x_label_area_size(34)
        .y_label_area_size(54)
        .build_cartesian_2d(lo..hi, 0.0..top * 1.1)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("fraction")
        .draw()?;
    for (k, ((name, _), counts)) in sets.iter().zip(&fractions).enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        chart
            .draw_series(counts.iter().enumerate().map(|(b, &f)| {
                let x0 = lo + b as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, f)], colour.mix(0.45).filled())
            }))?
            .label(name.to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    written(&root, path)
}

/// One method's line of the data-scaling figure: (unique train actions, mean, spread) points.
#[derive(Clone, Debug)]
pub struct ScalingSeries {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// The data-scaling figure: test MSE against the number of unique training actions (log
/// scale), one line per method, error bars of one spread over seeds.
pub fn plot_scaling(path: &Path, title: &str, series: &[ScalingSeries]) -> Result<()> {
    register_font();
    let all: Vec<&(f64, f64, f64)> = series.iter().flat_map(|s| &s.points).collect();
    let x_min = all.iter().map(|p| p.0).fold(f64::MAX, f64::min).max(1.0);
    let x_max = all
        .iter()
        .map(|p| p.0)
        .fold(1.0f64, f64::max)
        .max(x_min * 1.5);
    let y_max = all
        .iter()
        .map(|p| p.1 + p.2)
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", fitted_size(&root, title, 20)))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((x_min * 0.8..x_max * 1.25).log_scale(), 0.0..y_max * 1.1)?;
    // The x axis is labelled at the sizes measured, not at a log axis's powers of ten (which
    // a figure of 20 to 160 actions would show one of).
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_label_formatter(&|_| String::new())
        .x_desc("unique training actions")
        .y_desc("test MSE (normalised)")
        .draw()?;
    let mut sizes: Vec<f64> = all.iter().map(|p| p.0).collect();
    sizes.sort_by(f64::total_cmp);
    sizes.dedup();
    let style =
        TextStyle::from(("sans-serif", 15).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    for &x in &sizes {
        let (px, py) = chart.backend_coord(&(x, 0.0));
        root.draw(&PathElement::new(vec![(px, py), (px, py + 5)], BLACK))?;
        root.draw(&Text::new(format!("{x}"), (px, py + 7), style.clone()))?;
    }
    for (k, s) in series.iter().enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart.draw_series(s.points.iter().map(|&(x, m, e)| {
            ErrorBar::new_vertical(x, (m - e).max(0.0), m, m + e, colour.filled(), 8)
        }))?;
        chart.draw_series(
            s.points
                .iter()
                .map(|&(x, m, _)| Circle::new((x, m), 4, colour.filled())),
        )?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    written(&root, path)
}

/// `loss.png` of a pretraining run, from its per-step metrics.
pub fn plot_pretraining_curve(dir: &RunDir, title: &str) -> Result<()> {
    let rows: Vec<StepMetrics> = dir.read_metrics()?;
    let points: Vec<(f64, f64)> = rows
        .iter()
        .map(|m| (m.step as f64, f64::from(m.loss)))
        .collect();
    plot_loss(&dir.loss_plot(), title, "step", &points)
}

/// `loss.png` of an evaluation that trains (a probe, Sup, Sup+Aug), from its per-epoch
/// metrics.
pub fn plot_training_curve(dir: &RunDir, title: &str) -> Result<()> {
    let rows: Vec<EpochMetrics> = dir.read_metrics()?;
    let points: Vec<(f64, f64)> = rows
        .iter()
        .map(|m| (m.epoch as f64, f64::from(m.loss)))
        .collect();
    plot_loss(&dir.loss_plot(), title, "epoch", &points)
}

/// The largest font size, `size` at most and 10 at least, at which `text` fits across `area`
/// within its margins: a caption is never cut off at the figure's edges.
fn fitted_size<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    text: &str,
    size: u32,
) -> u32 {
    let room = area.dim_in_pixel().0.saturating_sub(2 * CAPTION_MARGIN);
    (10..=size.max(10))
        .rev()
        .find(|&s| {
            area.estimate_text_size(text, &TextStyle::from(("sans-serif", s).into_font()))
                .is_ok_and(|(w, _)| w <= room)
        })
        .unwrap_or(10)
}

/// The space a caption keeps from each side of its figure, pixels.
const CAPTION_MARGIN: u32 = 12;

/// A row of bars: the method, and per task its mean and spread (where it ran).
type BarRow = (String, Vec<Option<(f64, f64)>>);

/// A table of the paper's (Table 1 or 2) as a figure: per task, one bar per method (the mean
/// over seeds, the sample spread as an error bar) from this run, and below it, apart and
/// labelled, the paper's real-robot figures. Each method keeps its colour in both panels.
pub fn plot_table(
    path: &Path,
    table: &aurl_learn::eval::tables::Table,
    y_desc: &str,
) -> Result<()> {
    register_font();
    let mut methods: Vec<String> = table.methods.clone();
    for (m, _) in &table.paper {
        if !methods.contains(m) {
            methods.push(m.clone());
        }
    }
    let colour =
        |m: &str| Palette99::pick(methods.iter().position(|n| n == m).unwrap_or(0)).to_rgba();
    let simulated: Vec<BarRow> = table
        .methods
        .iter()
        .map(|m| {
            let row = table
                .tasks
                .iter()
                .map(|t| {
                    let cell = table.cells.get(m).and_then(|r| r.get(t))?;
                    Some((cell.mean, cell.std.unwrap_or(0.0)))
                })
                .collect();
            (m.clone(), row)
        })
        .collect();
    let paper: Vec<BarRow> = table
        .paper
        .iter()
        .map(|(m, row)| (m.clone(), row.iter().map(|v| v.map(|v| (v, 0.0))).collect()))
        .collect();
    let root = BitMapBackend::new(path, (1200, 1000)).into_drawing_area();
    root.fill(&WHITE)?;
    // The table's title once, above both panels, each panel's caption short: a title as long
    // as Table 2's does not fit a panel's caption beside what the panel shows.
    let (heading, body) = root.split_vertically(40);
    heading.titled(
        &table.title,
        ("sans-serif", fitted_size(&heading, &table.title, 20)),
    )?;
    let panels = body.split_evenly((2, 1));
    let captions = [
        "in simulation (this run; mean, error bar: spread over seeds)".to_string(),
        "the paper, on the real robot (not comparable bar by bar)".to_string(),
    ];
    for ((panel, rows), caption) in panels.iter().zip([&simulated, &paper]).zip(captions) {
        let values = rows.iter().flat_map(|(_, r)| r.iter().flatten());
        let (lo, hi) = values.fold((0.0f64, 1e-3f64), |(lo, hi), &(m, s)| {
            (lo.min(m - s), hi.max(m + s))
        });
        let n = table.tasks.len();
        let mut chart = ChartBuilder::on(panel)
            .caption(&caption, ("sans-serif", fitted_size(panel, &caption, 18)))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..n as f64 - 0.5, lo * 1.1..hi * 1.1)?;
        let tasks = table.tasks.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|x| {
                let i = x.round();
                match tasks.get(i as usize) {
                    Some(t) if (x - i).abs() < 1e-6 && i >= 0.0 => t.clone(),
                    _ => String::new(),
                }
            })
            .y_desc(y_desc)
            .draw()?;
        let width = 0.8 / rows.len().max(1) as f64;
        for (k, (method, row)) in rows.iter().enumerate() {
            let c = colour(method);
            let bars: Vec<(f64, f64, f64)> = row
                .iter()
                .enumerate()
                .filter_map(|(t, v)| {
                    v.map(|(m, s)| (t as f64 - 0.4 + (k as f64 + 0.5) * width, m, s))
                })
                .collect();
            chart
                .draw_series(bars.iter().map(|&(x, m, _)| {
                    Rectangle::new([(x - width * 0.45, 0.0), (x + width * 0.45, m)], c.filled())
                }))?
                .label(method.clone())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
            chart.draw_series(
                bars.iter().filter(|b| b.2 > 0.0).map(|&(x, m, s)| {
                    ErrorBar::new_vertical(x, m - s, m, m + s, BLACK.filled(), 6)
                }),
            )?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    written(&root, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A caption as long as Table 2's title is made smaller until it fits its figure; a short
    /// one keeps its size.
    #[test]
    fn captions_are_sized_to_fit_their_figure() {
        register_font();
        let mut buffer = vec![0u8; 1200 * 40 * 3];
        let area = BitMapBackend::with_buffer(&mut buffer, (1200, 40)).into_drawing_area();
        let long = "Table 2: normalised distance of rollouts to the desired sound (0: a repeat's; lower is better): in simulation (this run; mean, error bar: spread over seeds)";
        let width = |s: u32| {
            area.estimate_text_size(long, &TextStyle::from(("sans-serif", s).into_font()))
                .unwrap()
                .0
        };
        assert!(
            width(18) > 1200 - 2 * CAPTION_MARGIN,
            "the test's caption must overflow"
        );
        let size = fitted_size(&area, long, 18);
        assert!(
            size < 18 && width(size) <= 1200 - 2 * CAPTION_MARGIN,
            "{size}"
        );
        assert_eq!(fitted_size(&area, "shaking: waveform", 16), 16);
    }
}
