//! The whole protocol (`aurl reproduce`) on a tiny configuration, as the demo runs it: killed
//! with SIGKILL mid-way, the same command finishes it and its tables equal an uninterrupted
//! run's; a changed setting reruns exactly the stages downstream of it; Tables 1 and 2 agree
//! with an independent recomputation from the files they name (numpy, `scripts/check_tables.py`);
//! every image and sound the report references exists.

mod cli;
mod python;

use cli::{aurl, scratch, text};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// A protocol small enough for a test: one task, 30 actions x 2 repeats, two seeds, a
/// width-0.0625 encoder for two epochs.
fn protocol(probe_epochs: usize) -> serde_json::Value {
    serde_json::json!({
        "scale": "demo", "tasks": ["shaking"], "actions": 30, "repeats": 2,
        "collect_seed": 1, "test_actions": 8, "split_seed": 42, "preset": "reference-code",
        "seeds": [0, 1], "variants": ["aurl", "aa"], "width": 0.0625,
        "pretrain_epochs": 3, "pretrain_batch": 16, "warmup_epochs": 0,
        "probe_epochs": probe_epochs, "probe_batch": 16, "probe_lr": 0.001,
        "supervised_epochs": 2, "supervised_batch": 16, "supervised_lr": 0.001,
        "scaling_sizes": [5],
        "search": {"budget": 8, "population": 4, "elite": 0.25, "seed": 11},
        "rollout_seed": 7
    })
}

fn args(file: &Path, out: &Path) -> Vec<String> {
    [
        "reproduce",
        "--protocol",
        &file.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--threads",
        "1",
        "--jobs",
        "2",
    ]
    .map(str::to_string)
    .to_vec()
}

/// "N stages (M ran": the stages that ran.
fn ran(output: &str) -> usize {
    let at = output.find(" ran,").expect("the stage summary");
    let before = &output[..at];
    before[before.rfind('(').unwrap() + 1..].parse().unwrap()
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_protocol_resumes_after_sigkill_reruns_only_what_changed_and_its_tables_recompute() {
    let root = scratch("protocol", "tiny");
    std::fs::create_dir_all(&root).unwrap();
    let file = root.join("protocol.json");
    std::fs::write(&file, protocol(20).to_string()).unwrap();

    let whole = root.join("whole");
    let out = aurl(args(&file, &whole));
    assert!(out.status.success(), "{}", text(&out));
    let all = ran(&text(&out));
    assert!(all > 20, "{}", text(&out));

    // Killed once a pretraining stage has started, then the same command.
    let killed = root.join("killed");
    let mut child = Command::new(cli::AURL)
        .args(args(&file, &killed))
        .env("RUST_LOG", "error")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let marker = killed.join(".stages/shaking/pretrain-aurl-s0.json");
    let start = Instant::now();
    while !marker.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no pretraining started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    let _ = child.wait();
    let out = aurl(args(&file, &killed));
    assert!(out.status.success(), "{}", text(&out));
    for table in ["table-1.csv", "table-2.csv", "scaling.csv"] {
        assert_eq!(
            read(&killed.join("tables").join(table)),
            read(&whole.join("tables").join(table)),
            "{table} after a SIGKILL and a resume"
        );
    }

    // Nothing changed: nothing runs.
    let out = aurl(args(&file, &whole));
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(ran(&text(&out)), 0, "{}", text(&out));
    // The probe's epochs changed: the probes of both variants at both seeds, AuRL's scaling
    // point at both seeds, and the rollouts at both seeds; nothing upstream.
    std::fs::write(&file, protocol(21).to_string()).unwrap();
    let out = aurl(args(&file, &whole));
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(ran(&text(&out)), 2 * 2 + 2 + 2, "{}", text(&out));

    // The tables, recomputed by other code from the files they name.
    if let Some(python) = python::python_with_numpy_and_soundfile() {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_tables.py");
        let out = Command::new(&python)
            .arg(script)
            .arg(&whole)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        println!("{}", String::from_utf8_lossy(&out.stdout));
    }

    // The report: every referenced file exists, and it shows both tables.
    let page = whole.join("report/index.html");
    let html = read(&page);
    for table in ["Table 1", "Table 2", "Data scaling", "Rollouts"] {
        assert!(html.contains(table), "{table}");
    }
    let mut referenced = 0;
    for attr in ["src=\"", "href=\""] {
        for piece in html.split(attr).skip(1) {
            let target = &piece[..piece.find('"').unwrap()];
            assert!(
                page.parent().unwrap().join(target).is_file(),
                "the report references {target}, which is not there"
            );
            referenced += 1;
        }
    }
    assert!(referenced > 10, "{referenced} references");
    assert!(html.contains("<audio controls src=\"media/"));
    let _ = std::fs::remove_dir_all(&root);
}
