//! The whole protocol (`aurl reproduce`) on a tiny configuration, as the demo runs it: killed
//! with SIGKILL mid-way, the same command finishes it and its tables equal an uninterrupted
//! run's; a changed setting reruns exactly the stages downstream of it; Tables 1 and 2 agree
//! with an independent recomputation from the files they name (numpy, `scripts/check_tables.py`);
//! every image and sound the report references exists, and the page opens in headless chromium
//! with no console error.

mod browser;
mod cli;
mod python;

use cli::{aurl, scratch, text};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// A protocol small enough for a test: one task, 30 actions x 2 repeats, two seeds, a
/// width-0.0625 encoder for two epochs; BYOL's variants aurl and aa, and SimSiam beyond the
/// paper.
fn protocol(probe_epochs: usize) -> serde_json::Value {
    serde_json::json!({
        "scale": "demo", "tasks": ["shaking"], "actions": 30, "repeats": 2,
        "collect_seed": 1, "test_actions": 8, "split_seed": 42, "preset": "reference-code",
        "seeds": [0, 1], "variants": ["aurl", "aa"], "beyond": ["simsiam"], "width": 0.0625,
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

    // What --plan said the run would be, it was: its stages, and the episodes the rollouts
    // simulated (a row each in rollouts.csv).
    let plan = cli::succeed(&[
        "reproduce",
        "--protocol",
        &file.display().to_string(),
        "--plan",
    ]);
    let totals: Vec<usize> = plan
        .lines()
        .find(|l| l.contains(" stages, ") && l.ends_with(" training clips"))
        .unwrap_or_else(|| panic!("{plan}"))
        .split(' ')
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(totals[0], all, "{plan}");
    let rollouts_row: usize = plan
        .lines()
        .find(|l| l.starts_with("| rollouts |"))
        .and_then(|l| l.split('|').nth(3))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("{plan}"));
    let rolled: usize = (0..2)
        .map(|s| {
            read(&whole.join(format!("shaking/rollouts-s{s}/rollouts.csv")))
                .lines()
                .count()
                - 1
        })
        .sum();
    assert_eq!(rollouts_row, rolled, "{plan}");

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
    // The probe's epochs changed: the probes of both variants and of SimSiam at both seeds,
    // AuRL's scaling point at both seeds, and the rollouts at both seeds; nothing upstream.
    std::fs::write(&file, protocol(21).to_string()).unwrap();
    let out = aurl(args(&file, &whole));
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(ran(&text(&out)), 3 * 2 + 2 + 2, "{}", text(&out));
    // SimSiam's row is Table 1's, labelled beyond the paper, from its own pretraining; Table 2
    // keeps the paper's methods.
    let table_1 = read(&whole.join("tables/table-1.csv"));
    assert!(table_1.contains("SimSiam (beyond the paper)"), "{table_1}");
    assert!(!read(&whole.join("tables/table-2.csv")).contains("SimSiam"));
    let probe = read(&whole.join("shaking/eval-simsiam-s0/config.toml"));
    assert!(
        probe.contains("shaking/pretrain-simsiam-aurl-s0"),
        "{probe}"
    );
    let pretraining = read(&whole.join("shaking/pretrain-simsiam-aurl-s0/config.toml"));
    assert!(
        pretraining.contains("method = \"simsiam\""),
        "{pretraining}"
    );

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

    // A stage's command, as the report prints it, makes the stage's files by hand: the AuRL
    // probe's and Sup's predictions to the bit (one thread, as the protocol ran).
    for stage in ["eval-aurl-s0", "eval-sup-s1"] {
        let marker: serde_json::Value =
            serde_json::from_str(&read(&whole.join(format!(".stages/shaking/{stage}.json"))))
                .unwrap();
        let command = marker["commands"][0].as_str().unwrap();
        assert!(
            read(&whole.join("report/report.md")).contains(command),
            "{command}"
        );
        let mut words = shlex::split(command).unwrap();
        assert_eq!(words.remove(0), "aurl");
        let by_hand = root.join(format!("by-hand-{stage}"));
        let at = words.iter().position(|w| w == "--out").unwrap();
        words[at + 1] = by_hand.display().to_string();
        words.extend(["--threads".to_string(), "1".to_string()]);
        let out = aurl(&words);
        assert!(out.status.success(), "{command}: {}", text(&out));
        assert_eq!(
            read(&by_hand.join("predictions.csv")),
            read(&whole.join("shaking").join(stage).join("predictions.csv")),
            "{command}"
        );
    }

    // The report: every referenced file exists, and it shows both tables.
    let page = whole.join("report/index.html");
    let html = read(&page);
    for table in ["Table 1", "Table 2", "Data scaling", "Rollouts"] {
        assert!(html.contains(table), "{table}");
    }
    // Each table is one per task, the simulation beside the paper.
    assert_eq!(html.matches("<caption>shaking</caption>").count(), 2);
    assert_eq!(html.matches("<th>the paper (real robot)</th>").count(), 2);
    let referenced = browser::assert_references_exist(&page);
    assert!(referenced > 10, "{referenced} references");
    assert!(html.contains("<audio controls src=\"media/"));

    // In a real browser: the page loads with no console error and shows its tables and
    // images; the same check on a copy with one image missing does report it.
    if let Some(browser) = browser::chromium() {
        let (seen, errors) = browser::open_in_browser(&browser, &page);
        assert!(errors.is_empty(), "errors in the browser: {errors:#?}");
        // Table 1's and Table 2's for the one task, and the stages'.
        assert!(seen["tables"].as_u64().unwrap() >= 3, "{seen}");
        assert!(seen["images"].as_u64().unwrap() >= 10, "{seen}");
        assert!(seen["audio"].as_u64().unwrap() >= 4, "{seen}");
        // Each shown rollout's video beside its sound, and the desired action's.
        assert_eq!(seen["videos"], seen["audio"], "{seen}");
        // Nothing scrolls sideways in a window 1 280 pixels wide.
        assert_eq!(seen["width"], 1280, "{seen}");
        assert!(seen["scroll_width"].as_u64().unwrap() <= 1280, "{seen}");
        let broken = page.with_file_name("broken.html");
        std::fs::write(
            &broken,
            html.replacen("<h2>", "<img src=\"media/missing.png\" alt=\"x\"><h2>", 1),
        )
        .unwrap();
        let (_, errors) = browser::open_in_browser(&browser, &broken);
        assert!(
            errors.iter().any(|e| e.contains("missing.png")),
            "a missing image goes unnoticed: {errors:#?}"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// Every setting of a protocol at the edges of what its stages take, just inside and just
/// outside: `--plan` and a run accept the same and refuse the same with the same message, which
/// names the field and its value; a run refuses before it creates anything (its `--out` cannot
/// be created, so an accepted run fails there, after the checks: no stage starts).
#[test]
fn every_protocol_setting_at_its_bounds_is_refused_alike_by_the_plan_and_a_run() {
    use serde_json::{Value, json};
    let root = scratch("protocol", "bounds");
    std::fs::create_dir_all(&root).unwrap();
    let blocker = root.join("a file");
    std::fs::write(&blocker, "not a directory").unwrap();
    let out = blocker.join("run");
    let file = root.join("protocol.json");
    const EPOCHS: u64 = 1_000_000;
    let max = json!(u64::MAX);
    // Each row: the settings changed from the tiny protocol (30 actions x 2 repeats, 8 test
    // actions, so 22 train actions and 44 train clips; batches of 16, variants aurl and aa),
    // each at a JSON pointer, and `None` where it is accepted, else what its refusal says.
    type Row<'a> = (Vec<(&'a str, Value)>, Option<&'a str>);
    let rows: Vec<Row> = vec![
        (vec![], None),
        (vec![("/scale", json!("paper"))], None),
        (vec![("/scale", json!("huge"))], Some("not a protocol")),
        (vec![("/unknown", json!(1))], Some("not a protocol")),
        (vec![("/tasks", json!([]))], Some("tasks = []")),
        (vec![("/tasks", json!(["tambourine"]))], None),
        (
            vec![("/tasks", json!(["shaking", "shaking"]))],
            Some("tasks = ["),
        ),
        (
            vec![("/tasks", json!(["../x"]))],
            Some("tasks = [\"../x\"]"),
        ),
        (vec![("/actions", json!(0))], Some("actions = 0")),
        (vec![("/actions", json!(16))], None),
        (vec![("/actions", json!(15))], Some("pretrain_batch = 16")),
        (vec![("/actions", json!(1_000_000))], None),
        (
            vec![("/actions", json!(1_000_001))],
            Some("actions = 1000001"),
        ),
        (vec![("/repeats", json!(1))], Some("repeats = 1")),
        (vec![("/repeats", json!(0))], Some("repeats = 0")),
        (vec![("/repeats", json!(10_000))], None),
        (vec![("/repeats", json!(10_001))], Some("repeats = 10001")),
        (
            vec![("/actions", json!(1_000_000)), ("/repeats", json!(10))],
            None,
        ),
        (
            vec![("/actions", json!(1_000_000)), ("/repeats", json!(11))],
            Some("actions x repeats = 11000000"),
        ),
        (vec![("/collect_seed", max.clone())], None),
        (vec![("/collect_seed", json!(-1))], Some("not a protocol")),
        (vec![("/test_actions", json!(0))], Some("test_actions = 0")),
        (vec![("/test_actions", json!(1))], None),
        (vec![("/test_actions", json!(22))], None),
        (
            vec![("/test_actions", json!(23))],
            Some("pretrain_batch = 16"),
        ),
        (
            vec![("/test_actions", json!(30))],
            Some("test_actions = 30"),
        ),
        (vec![("/split_seed", max.clone())], None),
        (vec![("/preset", json!("paper"))], None),
        (
            vec![("/preset", json!("reference"))],
            Some("preset = \"reference\""),
        ),
        (vec![("/preset", json!("../x"))], Some("preset = \"../x\"")),
        (vec![("/preset", json!(""))], Some("preset = \"\"")),
        (vec![("/seeds", json!([]))], Some("seeds = []")),
        (vec![("/seeds", json!([0, 0]))], Some("seeds = [0, 0]")),
        (vec![("/seeds", json!([u64::MAX]))], None),
        (vec![("/variants", json!([]))], None),
        (vec![("/variants", json!(["act"]))], None),
        (vec![("/beyond", json!([]))], None),
        (
            vec![("/beyond", json!(["simsiam", "simsiam"]))],
            Some("beyond = [\"simsiam\", \"simsiam\"]"),
        ),
        (
            vec![("/beyond", json!(["byol"]))],
            Some("beyond = [\"byol\"]: byol is the paper's method"),
        ),
        (vec![("/beyond", json!(["vicreg"]))], Some("not a protocol")),
        (
            vec![("/variants", json!(["aurl", "aurl"]))],
            Some("variants = [\"aurl\", \"aurl\"]"),
        ),
        (
            vec![("/variants", json!(["all"]))],
            Some("variants = [\"all\"] with tasks [\"shaking\"]"),
        ),
        (
            vec![
                ("/variants", json!(["all"])),
                ("/tasks", json!(["shaking", "swatting"])),
            ],
            None,
        ),
        (vec![("/width", json!(0.0))], Some("width = 0")),
        (vec![("/width", json!(-1.0))], Some("width = -1")),
        (vec![("/width", json!(1e-9))], None),
        (vec![("/width", json!(4.0))], None),
        (vec![("/width", json!(4.000001))], Some("width = 4.000001")),
        (vec![("/width", json!(1000.0))], Some("width = 1000")),
        (
            vec![("/pretrain_epochs", json!(0))],
            Some("pretrain_epochs = 0"),
        ),
        (vec![("/pretrain_epochs", json!(1))], None),
        (vec![("/pretrain_epochs", json!(EPOCHS))], None),
        (
            vec![("/pretrain_epochs", json!(EPOCHS + 1))],
            Some("pretrain_epochs = 1000001"),
        ),
        (vec![("/warmup_epochs", json!(2))], None),
        (
            vec![("/warmup_epochs", json!(3))],
            Some("warmup_epochs = 3"),
        ),
        (
            vec![("/pretrain_batch", json!(1))],
            Some("pretrain_batch = 1"),
        ),
        (vec![("/pretrain_batch", json!(2))], None),
        (vec![("/pretrain_batch", json!(44))], None),
        (
            vec![("/pretrain_batch", json!(45))],
            Some("pretrain_batch = 45"),
        ),
        (vec![("/probe_epochs", json!(0))], Some("probe_epochs = 0")),
        (vec![("/probe_epochs", json!(1))], None),
        (vec![("/probe_epochs", json!(EPOCHS))], None),
        (
            vec![("/probe_epochs", json!(EPOCHS + 1))],
            Some("probe_epochs = 1000001"),
        ),
        (vec![("/probe_batch", json!(1))], Some("probe_batch = 1")),
        (vec![("/probe_batch", json!(2))], None),
        (vec![("/probe_batch", max.clone())], None),
        (vec![("/probe_lr", json!(0.0))], Some("probe_lr = 0")),
        (vec![("/probe_lr", json!(-1e-3))], Some("probe_lr = -0.001")),
        (vec![("/probe_lr", json!(f64::MIN_POSITIVE))], None),
        (vec![("/probe_lr", json!(f64::MAX))], None),
        (
            vec![("/supervised_epochs", json!(0))],
            Some("supervised_epochs = 0"),
        ),
        (vec![("/supervised_epochs", json!(1))], None),
        (vec![("/supervised_epochs", json!(EPOCHS))], None),
        (
            vec![("/supervised_epochs", json!(EPOCHS + 1))],
            Some("supervised_epochs = 1000001"),
        ),
        (
            vec![("/supervised_batch", json!(1))],
            Some("supervised_batch = 1"),
        ),
        (vec![("/supervised_batch", json!(2))], None),
        (vec![("/supervised_batch", json!(44))], None),
        (
            vec![("/supervised_batch", json!(45))],
            Some("supervised_batch = 45"),
        ),
        (
            vec![("/supervised_lr", json!(0.0))],
            Some("supervised_lr = 0"),
        ),
        (
            vec![("/supervised_lr", json!(-1.0))],
            Some("supervised_lr = -1"),
        ),
        (vec![("/supervised_lr", json!(f64::MIN_POSITIVE))], None),
        (vec![("/scaling_sizes", json!([]))], None),
        (
            vec![("/scaling_sizes", json!([0]))],
            Some("scaling_sizes = [0]"),
        ),
        (vec![("/scaling_sizes", json!([1, 21]))], None),
        (
            vec![("/scaling_sizes", json!([5, 22]))],
            Some("scaling_sizes = [5, 22]"),
        ),
        (vec![("/search/budget", json!(4))], None),
        (
            vec![("/search/budget", json!(3))],
            Some("search.population 4 and budget 3"),
        ),
        (vec![("/search/budget", json!(1_000_000))], None),
        (
            vec![("/search/budget", json!(1_000_001))],
            Some("search.budget 1000001"),
        ),
        (vec![("/search/population", json!(2))], None),
        (
            vec![("/search/population", json!(1))],
            Some("search.population 1 and budget"),
        ),
        (vec![("/search/population", json!(8))], None),
        (
            vec![("/search/population", json!(9))],
            Some("search.population 9 and budget 8"),
        ),
        (vec![("/search/elite", json!(1.0))], None),
        (
            vec![("/search/elite", json!(1.000001))],
            Some("search.elite 1.000001"),
        ),
        (vec![("/search/elite", json!(f64::MIN_POSITIVE))], None),
        (vec![("/search/elite", json!(0.0))], Some("search.elite 0")),
        (vec![("/search/seed", max.clone())], None),
        (vec![("/rollout_seed", max.clone())], None),
    ];
    for (changes, refusal) in rows {
        let mut p = protocol(20);
        for (pointer, value) in &changes {
            match p.pointer_mut(pointer) {
                Some(slot) => *slot = value.clone(),
                None => {
                    let key = pointer.trim_start_matches('/');
                    p.as_object_mut().unwrap().insert(key.into(), value.clone());
                }
            }
        }
        std::fs::write(&file, p.to_string()).unwrap();
        let what = format!("{changes:?}");
        let protocol_file = file.display().to_string();
        let plan = aurl(["reproduce", "--protocol", &protocol_file, "--plan"]);
        let run = aurl(args(&file, &out));
        cli::assert_no_panic(&plan, &what);
        cli::assert_no_panic(&run, &what);
        // What each says, without a backtrace (where the environment asks for one).
        let says = |o: &std::process::Output| {
            let all = String::from_utf8_lossy(&o.stderr).to_string();
            all.split("\n\nStack backtrace:")
                .next()
                .unwrap()
                .to_string()
        };
        let run_says = says(&run);
        assert!(!run.status.success(), "{what}: the run started");
        match refusal {
            None => {
                assert!(
                    plan.status.success(),
                    "{what}: --plan refused: {}",
                    text(&plan)
                );
                assert!(text(&plan).contains(" stages, "), "{what}: {}", text(&plan));
                assert!(
                    run_says.contains(&format!("creating {}", out.display())),
                    "{what}: the run refused: {run_says}"
                );
            }
            Some(message) => {
                let plan_says = says(&plan);
                assert!(!plan.status.success(), "{what}: --plan accepted it");
                assert!(
                    plan_says.contains(message),
                    "{what}: {message:?} not in {plan_says}"
                );
                assert_eq!(plan_says, run_says, "{what}: --plan and the run disagree");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// Every variant of the paper, over a one- and a two-microphone task: `all` pretrains once over
/// both and both tasks' AuRL+All rows probe that one encoder; Table 1 has every row for both.
#[test]
fn every_variant_runs_over_a_one_and_a_two_microphone_task() {
    let root = scratch("protocol", "variants");
    std::fs::create_dir_all(&root).unwrap();
    let mut p = protocol(20);
    p["tasks"] = serde_json::json!(["shaking", "swatting"]);
    p["variants"] = serde_json::json!(["aurl", "act", "aa", "all"]);
    p["beyond"] = serde_json::json!([]);
    p["seeds"] = serde_json::json!([0]);
    let file = root.join("protocol.json");
    std::fs::write(&file, p.to_string()).unwrap();
    let run = root.join("run");
    let out = aurl(args(&file, &run));
    assert!(out.status.success(), "{}", text(&out));
    assert!(run.join("all/pretrain-all-s0/checkpoints").is_dir());
    assert!(!run.join("shaking/pretrain-all-s0").exists());
    for task in ["shaking", "swatting"] {
        let config = read(&run.join(task).join("eval-aurl-all-s0/config.toml"));
        assert!(config.contains("all/pretrain-all-s0"), "{config}");
    }
    let table = read(&run.join("tables/table-1.csv"));
    for method in [
        "Random", "Oracle", "Sup", "Sup+Aug", "AuRL", "AuRL+Act", "AuRL+AA", "AuRL+All",
    ] {
        for task in ["shaking", "swatting"] {
            assert!(
                table.contains(&format!("simulation,{method},{task},")),
                "{method} on {task}:\n{table}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

/// With ImageNet weights (`--video-weights`), the collection stores the paper's five frames an
/// episode and Table 1 has the video baseline, probed on those frames' features; with
/// data2vec's (`--audio-weights`), the audio baseline. Table 2, as the paper's, has neither.
/// Without the weights, neither row (the other tests).
#[test]
fn the_pretrained_baselines_weights_add_their_rows_to_table_1() {
    if !cli::renders_here() {
        return;
    }
    let root = scratch("protocol", "video");
    std::fs::create_dir_all(&root).unwrap();
    let mut p = protocol(20);
    p["variants"] = serde_json::json!(["aurl"]);
    p["beyond"] = serde_json::json!([]);
    p["seeds"] = serde_json::json!([0]);
    let file = root.join("protocol.json");
    std::fs::write(&file, p.to_string()).unwrap();
    let run = root.join("run");
    // A narrow torchvision ResNet-18 (the reference fixture's): the same code as ImageNet's.
    let weights =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("learn/tests/fixtures/resnet18_reference.pth");
    let snapshot = Path::new(env!("CARGO_MANIFEST_DIR")).join("learn/tests/fixtures/data2vec_tiny");
    let mut words = args(&file, &run);
    words.extend([
        "--video-weights".into(),
        weights.display().to_string(),
        "--audio-weights".into(),
        snapshot.display().to_string(),
    ]);
    let out = aurl(&words);
    assert!(out.status.success(), "{}", text(&out));
    let metadata = read(&run.join("shaking/data/dataset.json"));
    let frames: serde_json::Value = serde_json::from_str(&metadata).unwrap();
    assert_eq!(
        frames["frames"],
        serde_json::json!({"count": 5, "width": 224, "height": 224})
    );
    let config = read(&run.join("shaking/eval-pre-video-s0/config.toml"));
    assert!(config.contains("method = \"pre-video\""), "{config}");
    assert!(config.contains("resnet18_reference.pth"), "{config}");
    let table_1 = read(&run.join("tables/table-1.csv"));
    assert!(
        table_1.contains("simulation,Pre. video,shaking,"),
        "{table_1}"
    );
    assert!(!read(&run.join("tables/table-2.csv")).contains("Pre. video"));
    let recorded: serde_json::Value =
        serde_json::from_str(&read(&run.join("protocol.json"))).unwrap();
    assert_eq!(recorded["video_weights"], weights.display().to_string());
    // Weights that are not there are refused before anything runs.
    let mut words = args(&file, &root.join("missing"));
    words.extend(["--video-weights".into(), "/nonexistent/r18.pth".into()]);
    let out = aurl(&words);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("--video-weights /nonexistent/r18.pth: no such file"),
        "{}",
        text(&out)
    );
    let _ = std::fs::remove_dir_all(&root);
}
