//! `aurl report`: one page (HTML, and the same in Markdown) of a protocol run: the paper's
//! findings checked against the simulated numbers, Tables 1 and 2 beside the paper's
//! real-robot figures, the data-scaling figures, a few rollouts per task (the desired and the
//! produced sound as waveforms and spectrograms, both playable, and each rollout's video from
//! the cell's camera where the backend filmed it), the training curves, the
//! configuration, the software and data versions, each stage's time, and the commands that
//! remake the numbers. The page and everything it shows sit in one folder (`media/` beside
//! it), so the folder can be copied or served as it is; it loads nothing from the network.

use crate::html::{STYLE, escape, media, sig3};
use crate::plot::plot_audio;
use crate::protocol::Outcome;
use anyhow::{Context, Result};
use aurl_learn::eval::rollout::TRUTH;
use aurl_learn::eval::tables::{Table, label};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Rollouts shown per task: of those whose sounds the protocol keeps.
const SHOWN: usize = 3;
const _: () = assert!(SHOWN <= crate::protocol::KEPT_SOUNDS);

/// The backticks that fence `text` in Markdown: one more than its longest run of backticks (at
/// least `min`), so that no run inside closes the fence.
fn fence(text: &str, min: usize) -> String {
    let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    "`".repeat((longest + 1).max(min))
}

/// `text` as a Markdown code span that a CommonMark reader shows literally, whatever it holds:
/// a backtick in a path would otherwise close the span and hand the rest (`<script>` included)
/// to the renderer as Markdown and raw HTML. The fence is longer than any backtick run inside;
/// a space pads each side where the text starts or ends with a backtick (or with a space at
/// both ends), since a reader strips one space from each side of a span. A line break, which
/// would end a table's row, shows as `␤`: a visible mark, so that the span never names a
/// different path (with a space) without saying so.
fn code_span(text: &str) -> String {
    if text.is_empty() {
        // Two backticks alone are no span: one space is what shows nothing in code.
        return "` `".into();
    }
    let text = text.replace("\r\n", "␤").replace(['\n', '\r'], "␤");
    let fence = fence(&text, 1);
    let pad = text.starts_with('`')
        || text.ends_with('`')
        || (text.starts_with(' ') && text.ends_with(' ') && !text.trim().is_empty());
    let pad = if pad { " " } else { "" };
    format!("{fence}{pad}{text}{pad}{fence}")
}

/// One finding of the paper, checked: what it says, whether it holds here, and the numbers.
pub struct Finding {
    pub claim: String,
    pub holds: bool,
    pub numbers: String,
}

fn cell(t: &Table, method: &str, task: &str) -> Option<f64> {
    t.cells
        .get(method)
        .and_then(|r| r.get(task))
        .map(|c| c.mean)
}

/// The paper's findings, task by task, measured on this run.
pub fn findings(outcome: &Outcome) -> Vec<Finding> {
    let mut out = Vec::new();
    let (t1, t2) = (&outcome.table_1, &outcome.table_2);
    for task in &t1.tasks {
        if let (Some(a), Some(s)) = (cell(t1, label::AURL, task), cell(t1, label::SUP, task)) {
            out.push(Finding {
                claim: format!("{task}: AuRL's test MSE below Sup's"),
                holds: a < s,
                numbers: format!("AuRL {}, Sup {}", sig3(a), sig3(s)),
            });
        }
        if let (Some(a), Some(s)) = (cell(t1, label::SUP_AUG, task), cell(t1, label::SUP, task)) {
            out.push(Finding {
                claim: format!("{task}: Sup+Aug's test MSE above Sup's"),
                holds: a > s,
                numbers: format!("Sup+Aug {}, Sup {}", sig3(a), sig3(s)),
            });
        }
        if let Some(series) = outcome.scaling.get(task) {
            let of = |label: &str| series.iter().find(|s| s.label == label);
            if let (Some(a), Some(s)) = (of(label::AURL), of(label::SUP))
                && a.points.len() >= 2
                && a.points.len() == s.points.len()
            {
                let gain = |k: usize| (s.points[k].1 - a.points[k].1) / s.points[k].1;
                let (small, large) = (gain(0), gain(a.points.len() - 1));
                out.push(Finding {
                    claim: format!(
                        "{task}: AuRL's relative gain over Sup largest with the least data"
                    ),
                    holds: small > large,
                    numbers: format!(
                        "gain {:.0} % at {} train actions, {:.0} % at {}",
                        100.0 * small,
                        a.points[0].0,
                        100.0 * large,
                        a.points[a.points.len() - 1].0
                    ),
                });
            }
        }
        if let (Some(a), Some(s)) = (cell(t2, label::AURL, task), cell(t2, label::SUP, task)) {
            out.push(Finding {
                claim: format!("{task}: AuRL's rollouts closer to the desired sound than Sup's"),
                holds: a < s,
                numbers: format!("normalised distance AuRL {}, Sup {}", sig3(a), sig3(s)),
            });
        }
    }
    out
}

/// Per task, one table: each method's simulated figure beside the paper's real-robot one.
fn html_table(t: &Table) -> String {
    let mut out = format!(
        "<h3>{}</h3>\n<p>Simulation: mean ± sample standard deviation over training seeds (seeds in brackets), three significant figures. The paper: its real-robot figure, beside it but not comparable cell by cell.</p>\n<div class=\"tables\">\n",
        escape(&t.title)
    );
    for task in &t.tasks {
        let _ = writeln!(
            out,
            "<table><caption>{}</caption><thead><tr><th>method</th><th>simulation</th><th>the paper (real robot)</th></tr></thead><tbody>",
            escape(task)
        );
        for (m, sim, paper) in t.side_by_side(task) {
            let _ = writeln!(
                out,
                "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(m),
                sim.map_or("–".into(), |c| escape(&c.shown())),
                paper.map_or("–".into(), |v| format!("{v:.2}"))
            );
        }
        out.push_str("</tbody></table>\n");
    }
    out.push_str("</div>\n");
    out
}

/// Writes the report into `ROOT/report/` and returns the page's path.
pub fn write(outcome: &Outcome, command: &str) -> Result<PathBuf> {
    let dir = outcome.root.join("report");
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir.join("media"))?;
    let mut html = String::new();
    let mut md = String::new();
    let scale = format!("{:?}", outcome.protocol.scale).to_lowercase();
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>aurl: the paper's experiments in simulation ({scale})</title>\n{STYLE}</head><body>\n<h1>aurl: the paper's experiments in simulation</h1>\n<p>Scale <b>{scale}</b>: {} on {}. Every number here was measured in this run, in the simulator; nothing was tuned towards the paper's figures, which stand apart, labelled. Remade by <code>{}</code>.</p>\n",
        escape(&format!(
            "{} unique actions x {} repeats per task, {} test actions, seeds {:?}",
            outcome.protocol.actions,
            outcome.protocol.repeats,
            outcome.protocol.test_actions,
            outcome.protocol.seeds
        )),
        escape(&outcome.protocol.tasks.join(", ")),
        escape(command)
    );
    let _ = writeln!(
        md,
        "# aurl: the paper's experiments in simulation ({scale})\n\nRemade by {}. Every number was measured in this run; the paper's real-robot figures stand apart.\n",
        code_span(command)
    );

    html.push_str("<h2>The paper's findings, in simulation</h2>\n<ul>\n");
    md.push_str("## The paper's findings, in simulation\n\n");
    for f in findings(outcome) {
        let (class, word) = if f.holds {
            ("yes", "holds")
        } else {
            ("no", "does not hold")
        };
        let _ = writeln!(
            html,
            "<li>{}: <span class=\"{class}\">{word}</span> ({})</li>",
            escape(&f.claim),
            escape(&f.numbers)
        );
        let _ = writeln!(md, "- {}: **{word}** ({})", f.claim, f.numbers);
    }
    html.push_str("</ul>\n");
    let _ = writeln!(
        html,
        "<p>{} is beyond the paper: the cross-entropy method's closest-sounding simulated action for each desired sound, an upper bound only a simulator allows. {} rolls out each recording's own action: it checks the scale of Table 2, on which a repeat scores 0.</p>",
        label::SEARCH,
        label::TRUTH
    );

    for (t, name) in [(&outcome.table_1, "table-1"), (&outcome.table_2, "table-2")] {
        html.push_str(&html_table(t));
        md.push('\n');
        md.push_str(&t.to_markdown());
        let png = format!("{name}.png");
        let link = media(&dir, &outcome.root.join("tables").join(&png), &png)?;
        let _ = writeln!(
            html,
            "<img src=\"{link}\" alt=\"{}\" width=\"900\">",
            escape(&t.title)
        );
        let _ = writeln!(md, "\n![{}]({link})\n", t.title);
    }
    for name in ["table-1.csv", "table-2.csv", "scaling.csv"] {
        let link = media(&dir, &outcome.root.join("tables").join(name), name)?;
        let _ = write!(html, "<a href=\"{link}\">{name}</a> ");
        let _ = write!(md, "[{name}]({link}) ");
    }
    html.push_str(
        "<p>The stages behind each number, and a command for each: <a href=\"#stages\">below</a>.</p>\n",
    );
    md.push_str("\n\nThe stages behind each number, and a command for each: at the end.\n");

    html.push_str("<h2>Data scaling</h2>\n");
    md.push_str("\n## Data scaling\n\n");
    for task in outcome.scaling.keys() {
        let name = format!("scaling-{task}.png");
        let link = media(&dir, &outcome.root.join("tables").join(&name), &name)?;
        let _ = writeln!(html, "<img src=\"{link}\" alt=\"data scaling on {task}\">");
        let _ = writeln!(md, "![data scaling on {task}]({link})");
    }

    html.push_str("<h2>Rollouts: the desired sound and what each method produced</h2>\n");
    md.push_str("\n## Rollouts\n\n");
    let seed = outcome.protocol.seeds[0];
    for task in &outcome.protocol.tasks {
        let rollouts = outcome.root.join(task).join(format!("rollouts-s{seed}"));
        let csv = std::fs::read_to_string(rollouts.join("rollouts.csv"))
            .with_context(|| format!("{}: no rollouts", rollouts.display()))?;
        let header: Vec<&str> = csv.lines().next().unwrap_or_default().split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n);
        let (Some(nc), Some(ec)) = (col("normalised"), col("episode")) else {
            continue;
        };
        let rows: Vec<Vec<&str>> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect())
            .collect();
        let mut episodes: Vec<&str> = rows.iter().map(|r| r[ec]).collect();
        episodes.dedup();
        let _ = writeln!(html, "<h3>{}</h3>", escape(task));
        let _ = writeln!(md, "### {task}\n");
        for episode in episodes.iter().take(SHOWN) {
            let number: usize = episode
                .parse()
                .with_context(|| format!("{}: episode {episode:?}", rollouts.display()))?;
            let desired_wav = outcome.datasets[task]
                .join("episodes")
                .join(format!("{number:06}.wav"));
            // The desired recording has no video of its own (a dataset keeps sound): its
            // action rolled out again, the truth row, shows what made it.
            let video_of = |m: &str| rollouts.join(m).join(format!("{number:06}.webp"));
            let shown = [("desired", desired_wav, None, video_of(TRUTH))]
                .into_iter()
                .chain(["aurl", "sup", "search"].into_iter().filter_map(|m| {
                    let row = rows.iter().find(|r| r[0] == m && r[ec] == *episode)?;
                    Some((
                        m,
                        rollouts.join(m).join(format!("{number:06}.wav")),
                        Some(row[nc]),
                        video_of(m),
                    ))
                }))
                .collect::<Vec<_>>();
            let _ = writeln!(
                html,
                "<h4>test episode {number}</h4><div class=\"rollout\">"
            );
            for (who, wav, score, video) in &shown {
                let stem = format!("{task}-{number:06}-{who}");
                let audio = aurl_gym::read_wav(wav)?;
                let png = dir.join("media").join(format!("{stem}.png"));
                plot_audio(&png, &audio, &format!("{task}, episode {number}: {who}"))?;
                let sound = media(&dir, wav, &format!("{stem}.wav"))?;
                let caption = match score {
                    Some(s) => match s.parse::<f64>() {
                        Ok(v) => format!("{who}: normalised distance {}", sig3(v)),
                        Err(_) => format!("{who}: normalised distance {s}"),
                    },
                    None => format!("{who} (the test recording)"),
                };
                let film = if video.is_file() {
                    let link = media(&dir, video, &format!("{stem}.webp"))?;
                    let what = match score {
                        Some(_) => format!("{who}'s rollout"),
                        None => "the desired action, rolled out again".to_string(),
                    };
                    let _ = writeln!(md, "- {what}: ![{stem} video]({link})");
                    format!(
                        "<img class=\"video\" src=\"{link}\" alt=\"{}\" title=\"{}\">",
                        escape(&what),
                        escape(&what)
                    )
                } else {
                    String::new()
                };
                let _ = write!(
                    html,
                    "<figure><figcaption>{}</figcaption><img src=\"media/{stem}.png\" alt=\"{}\"><audio controls src=\"{sound}\"></audio>{film}</figure>",
                    escape(&caption),
                    escape(&caption)
                );
                let _ = writeln!(
                    md,
                    "- {caption}: ![{stem}](media/{stem}.png) [sound]({sound})"
                );
            }
            html.push_str("</div>\n");
        }
    }

    html.push_str("<h2>Training curves (seed 0)</h2>\n");
    md.push_str("\n## Training curves\n\n");
    for (task, runs) in &outcome.runs {
        for (label, run) in runs {
            let png = run.join("loss.png");
            if png.exists() {
                let name = format!("loss-{task}-{}.png", file_stem(label));
                let link = media(&dir, &png, &name)?;
                let _ = writeln!(
                    html,
                    "<img src=\"{link}\" alt=\"{task} {label}\" width=\"580\">"
                );
                let _ = writeln!(md, "![{task} {label}]({link})");
            }
        }
    }

    html.push_str("<h2>Configuration, versions and stages</h2>\n");
    let protocol = serde_json::to_string_pretty(&outcome.protocol).expect("protocols serialise");
    let _ = writeln!(
        html,
        "<p>aurl {} (burn 0.22). Datasets:</p><ul>",
        env!("CARGO_PKG_VERSION"),
    );
    for (task, d) in &outcome.datasets {
        let fingerprint = aurl_learn::train::run::DatasetRecord::of(d)
            .map(|r| r.fingerprint)
            .unwrap_or_else(|e| format!("unreadable: {e}"));
        let backend = aurl_learn::dataset::read_metadata(&aurl_learn::dataset::Layout::new(d))
            // A simulator says its engine's version under its own name ("mujoco": "3.17.0",
            // "rapier": "rapier3d-f64 0.36.1").
            .map(|m| match m.backend_settings[m.backend.as_str()].as_str() {
                Some(version) => format!("{} ({version})", m.backend),
                None => m.backend.clone(),
            })
            .unwrap_or_else(|e| format!("unreadable: {e}"));
        let _ = writeln!(
            html,
            "<li>{}: <code>{}</code>, recorded by {}, fingerprint <code>{}</code></li>",
            escape(task),
            escape(&d.display().to_string()),
            escape(&backend),
            escape(&fingerprint)
        );
    }
    let _ = writeln!(html, "</ul><pre>{}</pre>", escape(&protocol));
    let json = fence(&protocol, 3);
    let _ = writeln!(md, "\n## Configuration\n\n{json}json\n{protocol}\n{json}\n");
    html.push_str(
        "<h2 id=\"stages\">Stages, and the commands that remake each number</h2>\n<p>Each stage is a directory under the run. A cell of Table 1 is the mean over seeds of the stages <code>TASK/eval-METHOD-sSEED</code> (their <code>result.json</code>), one of Table 2 that of <code>TASK/rollouts-sSEED</code>, a point of the data-scaling figure that of <code>TASK/eval-METHOD-nN-sSEED</code>. Each stage's command makes the same files by hand; to compare, give it another <code>--out</code> (or <code>--run</code>) than the stage's own, whose files the tables read, and run the training commands (pretrain, probe, supervised) with <code>--threads 1</code>, as the protocol with <code>--threads 1</code>, for equal bits. The stages it reads come first in the table.</p>\n<table><thead><tr><th>stage</th><th>ran in this invocation</th><th>seconds</th><th style=\"text-align:left\">command</th></tr></thead><tbody>\n",
    );
    md.push_str("\n## Stages, and the commands that remake each number\n\n| stage | ran | seconds | command |\n|---|---|---|---|\n");
    for s in &outcome.stages {
        let ran = if s.ran { "yes" } else { "reused" };
        let commands: Vec<String> = s
            .commands
            .iter()
            .map(|c| format!("<code>{}</code>", escape(c)))
            .collect();
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{ran}</td><td>{:.1}</td><td style=\"text-align:left\">{}</td></tr>",
            escape(&s.name),
            s.seconds,
            commands.join("<br>")
        );
        // A table's cell ends at a `|`, in a code span too, unless escaped (GFM).
        let commands: Vec<String> = s
            .commands
            .iter()
            .map(|c| code_span(c).replace('|', "\\|"))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {ran} | {:.1} | {} |",
            code_span(&s.name).replace('|', "\\|"),
            s.seconds,
            commands.join(" then ")
        );
    }
    html.push_str("</tbody></table>\n</body></html>\n");
    let page = dir.join("index.html");
    aurl_gym::write_atomic(&page, html.as_bytes())?;
    aurl_gym::write_atomic(&dir.join("report.md"), md.as_bytes())?;
    Ok(page)
}

/// A row's label as a file name's part: lower case, each run of other characters than letters
/// and digits one `-` ("SimSiam (beyond the paper)" is `simsiam-beyond-the-paper`).
fn file_stem(label: &str) -> String {
    let mut stem = String::new();
    for c in label.to_lowercase().chars() {
        if c.is_ascii_alphanumeric() {
            stem.push(c);
        } else if !stem.is_empty() && !stem.ends_with('-') {
            stem.push('-');
        }
    }
    stem.trim_end_matches('-').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row by row: labels as file names, which a Markdown link takes whole.
    #[test]
    fn labels_become_file_names_without_spaces_or_signs() {
        for (label, stem) in [
            ("AuRL", "aurl"),
            ("Sup+Aug", "sup-aug"),
            ("AuRL+AA", "aurl-aa"),
            ("SimSiam (beyond the paper)", "simsiam-beyond-the-paper"),
            ("Search (sim. only)", "search-sim-only"),
            ("pretrain-aurl", "pretrain-aurl"),
        ] {
            assert_eq!(file_stem(label), stem, "{label}");
        }
    }
    use crate::protocol::stage::StageLog;
    use crate::protocol::{Protocol, Scale};
    use pulldown_cmark::{Event, Options, Parser, Tag};
    use std::collections::BTreeMap;

    /// Each text, as a CommonMark reader reads the span back: the text itself.
    #[test]
    fn a_code_span_fences_and_pads_what_it_quotes() {
        let rows = [
            ("plain", "`plain`"),
            ("a`b", "``a`b``"),
            ("a```b`c", "````a```b`c````"),
            ("`lead", "`` `lead ``"),
            ("trail`", "`` trail` ``"),
            ("``", "``` `` ```"),
            (" both ", "`  both  `"),
            ("  ", "`  `"),
            ("", "` `"),
            ("two\nlines\r\nend", "`two␤lines␤end`"),
        ];
        for (text, span) in rows {
            assert_eq!(code_span(text), span, "{text:?}");
            let read: Vec<String> = Parser::new(&code_span(text))
                .filter_map(|e| match e {
                    Event::Code(c) => Some(c.to_string()),
                    _ => None,
                })
                .collect();
            let shown = if text.is_empty() { " " } else { text };
            assert_eq!(
                read,
                [shown.replace("\r\n", "␤").replace('\n', "␤")],
                "{text:?}"
            );
        }
        assert_eq!(fence("{\"a\": \"```\"}", 3), "````");
        assert_eq!(fence("{}", 3), "```");
    }

    /// A run directory whose name holds backticks, a pipe, a line break and `<script>`:
    /// report.md, read by a CommonMark reader with GFM's tables, shows the commands that name
    /// it literally, in code, and hands it no raw HTML.
    #[test]
    fn the_markdown_report_shows_a_hostile_run_directory_literally() {
        let base = std::env::temp_dir().join(format!("aurl-report-md-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let root = base.join("run `x` ``y``` <script>alert(1)</script> |\nz");
        std::fs::create_dir_all(root.join("tables")).unwrap();
        for name in [
            "table-1.png",
            "table-2.png",
            "table-1.csv",
            "table-2.csv",
            "scaling.csv",
        ] {
            std::fs::write(root.join("tables").join(name), b"-").unwrap();
        }
        let table = |title: &str| Table {
            title: title.into(),
            methods: vec![],
            tasks: vec![],
            cells: BTreeMap::new(),
            paper: vec![],
        };
        let split = format!(
            "aurl dataset split {} --test-actions 8 --seed 42",
            shlex::try_quote(&root.join("shaking/data").display().to_string()).unwrap()
        );
        let command = format!(
            "aurl reproduce --out {}",
            shlex::try_quote(&root.display().to_string()).unwrap()
        );
        let mut protocol = Protocol::of(Scale::Demo);
        protocol.tasks.clear();
        let outcome = Outcome {
            protocol,
            root: root.clone(),
            table_1: table("Table 1"),
            table_2: table("Table 2"),
            scaling: BTreeMap::new(),
            datasets: BTreeMap::new(),
            runs: BTreeMap::new(),
            stages: vec![StageLog {
                name: "shaking/data".into(),
                ran: true,
                seconds: 1.0,
                commands: vec![split.to_string(), command.clone()],
            }],
        };
        write(&outcome, &command).unwrap();
        let md = std::fs::read_to_string(root.join("report/report.md")).unwrap();

        let mut codes = Vec::new();
        let mut cells = 0;
        for event in Parser::new_ext(&md, Options::ENABLE_TABLES) {
            match event {
                Event::Code(c) => codes.push(c.to_string()),
                Event::Html(h) | Event::InlineHtml(h) => panic!("raw HTML {h:?} in\n{md}"),
                Event::Start(Tag::Table(_)) => cells = 0,
                Event::Start(Tag::TableCell) => cells += 1,
                _ => {}
            }
        }
        let shown = |c: &str| c.replace('\n', "␤");
        assert!(codes.contains(&shown(&command)), "{codes:#?}\n{md}");
        assert!(
            codes.contains(&shown(&split.to_string())),
            "{codes:#?}\n{md}"
        );
        // The stage table (the last): its header and one row of four cells (no row cut by the name).
        assert_eq!(cells, 8, "{md}");
        let mut html = String::new();
        pulldown_cmark::html::push_html(&mut html, Parser::new_ext(&md, Options::ENABLE_TABLES));
        assert!(!html.contains("<script"), "{html}");
        assert!(
            html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"),
            "{html}"
        );
        let page = std::fs::read_to_string(root.join("report/index.html")).unwrap();
        assert!(!page.contains("<script"), "{page}");
        let _ = std::fs::remove_dir_all(&base);
    }
}
