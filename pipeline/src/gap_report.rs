//! The page of `aurl gap --out DIR`: two datasets of one task side by side, standing alone
//! like the protocol's report (`DIR/index.html`, everything it shows in `DIR/media/`). It has
//! each side's scale of repeats beside the paper's real robot, the gap in Table 2's terms,
//! the learner's view (models scored on both test splits, where `--model` gives some),
//! every figure's distribution on both sides as a histogram, and paired examples: the same
//! action's nearest, middle and farthest pair, both sounds playable, their waveforms and
//! spectrograms side by side.

use crate::html::{STYLE, escape, media};
use crate::plot::{plot_audio, plot_histogram};
use anyhow::Result;
use aurl_gym::Audio;
use aurl_learn::dataset::Layout;
use aurl_learn::eval::transfer::Transfer;
use aurl_learn::gap::{Distribution, Gap, PairFigures, stats};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The page's file in the output directory.
pub const PAGE: &str = "index.html";

/// What each figure is, in its unit: the page's glossary.
pub const MEANINGS: [(&str, &str); 17] = [
    (
        "rms_dbfs.M",
        "microphone M's RMS level over the clip, dB re full scale",
    ),
    (
        "level_difference_db.M",
        "microphone M's RMS level against microphone 0's, dB",
    ),
    (
        "centroid_hz",
        "the power-weighted mean frequency of the clip, Hz",
    ),
    (
        "first_strike_s",
        "the first strike heard, s after the program's start (after the clip's start where the recording does not say)",
    ),
    (
        "strikes",
        "strikes heard: onsets rising 9 dB over the trough before them, 15 ms apart at least",
    ),
    (
        "modes",
        "modes fitted (RealImpact: spectral peaks 30 dB over the median, 10 % apart), over every microphone",
    ),
    ("mode_frequency_hz", "a fitted mode's frequency, Hz"),
    (
        "mode_decay_per_s",
        "a fitted mode's amplitude decay rate d (it rings as exp(-d t)), 1/s",
    ),
    (
        "action_distance",
        "the paired actions' distance in the task's action space scaled to [0, 1] per dimension",
    ),
    (
        "log_mel_l1_db",
        "mean absolute difference of the paper's mel features (what the encoder sees), dB",
    ),
    (
        "multiscale_spectral",
        "multi-scale spectral distance (FFT sizes 64 to 2048): relative L1 of magnitudes plus mean |log| difference",
    ),
    (
        "envelope_dtw",
        "the paper's audio distance: DTW between the clips' amplitude envelopes, raw",
    ),
    (
        "envelope_dtw_on_a / _on_b",
        "the same on A's or B's scale of repeats: 0 is as far as a repeat, 1 one spread further (Table 2's unit)",
    ),
    ("first_strike_difference_s", "B's first strike minus A's, s"),
    (
        "strike_difference / rms_difference_db.M",
        "B's strikes minus A's; B's level minus A's at microphone M, dB",
    ),
    (
        "centroid_difference_cents",
        "B's centroid against A's, cents (1200 an octave)",
    ),
    (
        "mode_error_cents / mode_decay_ratio",
        "matched modes' median frequency error in cents, and the geometric mean of B's decay over A's",
    ),
];

fn spread(d: Option<&Distribution>) -> String {
    d.map_or_else(
        || "-".into(),
        |d| format!("{:.3} [{:.3}, {:.3}] (n {})", d.median, d.p10, d.p90, d.n),
    )
}

fn number(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.2}"))
}

/// The pairs of clips nearest, in the middle and farthest by the envelope distance on B's
/// scale (raw where B has none).
fn examples(gap: &Gap) -> Vec<(&'static str, &PairFigures)> {
    let mut pairs: Vec<&PairFigures> = gap.pairs.iter().collect();
    let key = |p: &PairFigures| p.envelope_dtw_on_b.unwrap_or(p.envelope_dtw);
    pairs.sort_by(|x, y| key(x).total_cmp(&key(y)));
    let mut shown = Vec::new();
    if let (Some(first), Some(last)) = (pairs.first(), pairs.last()) {
        shown.push(("the nearest pair", *first));
        if pairs.len() > 2 {
            shown.push(("the middle pair", pairs[pairs.len() / 2]));
        }
        if pairs.len() > 1 {
            shown.push(("the farthest pair", *last));
        }
    }
    shown
}

/// Writes the page into `dir` (its media folder made again) and returns its path.
/// `paper_random` is the paper's real-robot Random row of Table 2 for the task, where it has
/// one.
pub fn write(
    gap: &Gap,
    learner: &[Transfer],
    dir: &Path,
    paper_random: Option<f64>,
    command: &str,
) -> Result<PathBuf> {
    let media_dir = dir.join("media");
    if media_dir.exists() {
        std::fs::remove_dir_all(&media_dir)?;
    }
    std::fs::create_dir_all(&media_dir)?;
    let mut html = String::new();
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>aurl gap: {task}</title>\n{STYLE}</head><body>\n<h1>How far two datasets of {task} sound apart</h1>\n<p>A is <code>{a}</code> ({ba}), B is <code>{b}</code> ({bb}); compared at {rate} Hz over {mics} microphone(s). Made by <code>{command}</code>. Every figure is computed from the audio alone, the same way on both sides.</p>\n",
        task = escape(&gap.task),
        a = escape(&gap.a.dir.display().to_string()),
        ba = escape(&gap.a.backend),
        b = escape(&gap.b.dir.display().to_string()),
        bb = escape(&gap.b.backend),
        rate = gap.rate,
        mics = gap.microphones.len(),
        command = escape(command),
    );

    html.push_str("<h2>Each side's scale</h2>\n<table><tr><th>side</th><th>backend</th><th>actions</th><th>episodes</th><th>repeats' distance, mean &plusmn; spread</th><th>random pairs on its scale, mean (median)</th></tr>\n");
    for (name, side) in [("A", &gap.a), ("B", &gap.b)] {
        let scale = side.repeats.map_or_else(
            || "no repeats that differ".into(),
            |r| format!("{:.4} &plusmn; {:.4} ({} pairs)", r.mean, r.std, r.pairs),
        );
        let random = side.random_pairs.map_or_else(
            || "-".into(),
            |d| format!("{:.2} ({:.2})", d.mean, d.median),
        );
        let _ = writeln!(
            html,
            "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{scale}</td><td>{random}</td></tr>",
            escape(&side.backend),
            side.actions,
            side.episodes
        );
    }
    if let Some(p) = paper_random {
        let _ = writeln!(
            html,
            "<tr><td>the paper's real UR10</td><td>Table 2, Random</td><td></td><td></td><td></td><td>{p:.2}</td></tr>"
        );
    }
    html.push_str("</table>\n<p>Random pairs: two different actions' recordings (the first repeat of one against the second of the other) on that side's scale of repeats. How far apart a wrong action sounds, in repeats; the paper's Random row of Table 2 is this figure on the real robot.</p>\n");

    let (exact, farthest) = gap.matching();
    let _ = writeln!(
        html,
        "<h2>The gap in Table 2's terms</h2>\n<p>{} actions paired ({exact} exactly; the farthest pair {farthest:.4} apart in the normalised action space), {} pairs of clips.</p>\n<table><tr><th>judged</th><th>mean normalised distance</th></tr><tr><td>A's sound of each action on B's scale</td><td>{}</td></tr><tr><td>B's sound of each action on A's scale</td><td>{}</td></tr></table>\n<p>As Table 2 judges a rollout: 0 is as close as one of that side's repeats. Beside that side's random pairs, it says whether the other side's sound of the right action is nearer than a wrong action.</p>",
        gap.action_pairs.len(),
        gap.pairs.len(),
        number(gap.a_on_b()),
        number(gap.b_on_a()),
    );

    if !learner.is_empty() {
        html.push_str("<h2>The learner's view</h2>\n<p>Each trained model (<code>aurl gap --model</code>) scored on both datasets' test splits, as Table 1 scores it on its own: the mean squared error of the action it hears, in its train split's normalised units. A model that does as well on the other side has learnt what carries over.</p>\n<table><tr><th>model</th><th>test split of</th><th>episodes</th><th>MSE</th></tr>\n");
        for t in learner {
            let _ = writeln!(
                html,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.4}</td></tr>",
                escape(&t.model),
                escape(&t.dataset.display().to_string()),
                t.test_episodes,
                t.mse
            );
        }
        html.push_str("</table>\n");
    }

    html.push_str("<h2>Per clip</h2>\n<table><tr><th>figure</th><th>A: median [p10, p90]</th><th>B: median [p10, p90]</th><th>histogram</th></tr>\n");
    let (values_a, values_b) = (
        stats::clip_values(&gap.clips_a),
        stats::clip_values(&gap.clips_b),
    );
    let names: std::collections::BTreeSet<&String> =
        gap.a.figures.keys().chain(gap.b.figures.keys()).collect();
    for name in names {
        let png = format!("clip-{}.png", name.replace('.', "-"));
        let empty = Vec::new();
        plot_histogram(
            &media_dir.join(&png),
            name,
            name,
            &[
                ("A", values_a.get(name).unwrap_or(&empty)),
                ("B", values_b.get(name).unwrap_or(&empty)),
            ],
        )?;
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td><img src=\"media/{png}\" alt=\"{} on both sides\" width=\"320\"></td></tr>",
            escape(name),
            spread(gap.a.figures.get(name)),
            spread(gap.b.figures.get(name)),
            escape(name)
        );
    }
    html.push_str("</table>\n");

    html.push_str("<h2>Per pair of the same action, B against A</h2>\n<table><tr><th>figure</th><th>median [p10, p90]</th><th>histogram</th></tr>\n");
    let pair_values = stats::pair_values(&gap.pairs);
    for (name, d) in &gap.pair_figures {
        let png = format!("pair-{}.png", name.replace('.', "-"));
        plot_histogram(
            &media_dir.join(&png),
            name,
            name,
            &[("pairs", &pair_values[name])],
        )?;
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{}</td><td><img src=\"media/{png}\" alt=\"{} over the pairs\" width=\"320\"></td></tr>",
            escape(name),
            spread(Some(d)),
            escape(name)
        );
    }
    html.push_str("</table>\n");

    html.push_str("<h2>Paired examples</h2>\n");
    for (what, pair) in examples(gap) {
        let _ = writeln!(
            html,
            "<h3>{what}: A's episode {} and B's episode {}</h3>\n<p>Envelope distance {:.4} raw, {} on A's scale, {} on B's; log-mel {:.2} dB; multi-scale {:.3}; strikes B minus A {}; action distance {:.4}.</p>\n<table><tr>",
            pair.episode_a,
            pair.episode_b,
            pair.envelope_dtw,
            number(pair.envelope_dtw_on_a),
            number(pair.envelope_dtw_on_b),
            pair.log_mel_l1_db,
            pair.multiscale_spectral,
            pair.strike_difference,
            pair.action_distance
        );
        for (side, summary, episode) in
            [("a", &gap.a, pair.episode_a), ("b", &gap.b, pair.episode_b)]
        {
            let wav = Layout::new(&summary.dir).audio(episode);
            let audio: Audio = aurl_gym::read_wav(&wav)?;
            let stem = format!("{side}-{episode:06}");
            let png = media_dir.join(format!("{stem}.png"));
            if !png.exists() {
                plot_audio(
                    &png,
                    &audio,
                    &format!(
                        "{} {}, episode {episode}",
                        side.to_uppercase(),
                        summary.backend
                    ),
                )?;
            }
            let sound = media(dir, &wav, &format!("{stem}.wav"))?;
            let caption = format!(
                "{}: {}, episode {episode}",
                side.to_uppercase(),
                summary.backend
            );
            let _ = write!(
                html,
                "<td style=\"text-align:left\"><p>{}</p><img src=\"media/{stem}.png\" alt=\"{}\" width=\"520\"><br><audio controls src=\"{sound}\"></audio></td>",
                escape(&caption),
                escape(&caption)
            );
        }
        html.push_str("</tr></table>\n");
    }

    html.push_str(
        "<h2>What each figure is</h2>\n<table><tr><th>figure</th><th>meaning, unit</th></tr>\n",
    );
    for (name, meaning) in MEANINGS {
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td style=\"text-align:left\">{}</td></tr>",
            escape(name),
            escape(meaning)
        );
    }
    html.push_str("</table>\n<p>The numbers behind this page: <a href=\"gap.json\">gap.json</a>, <a href=\"clips.csv\">clips.csv</a>, <a href=\"pairs.csv\">pairs.csv</a>.</p>\n</body></html>\n");
    let page = dir.join(PAGE);
    aurl_gym::write_atomic(&page, html.as_bytes())?;
    Ok(page)
}
