//! `aurl gap` as a user runs it: on the two committed small datasets (the same rattling
//! collection on MuJoCo and on rapier, `tests/fixtures/gap/make.sh`), and on the AuRL fixture's
//! import against a simulated one. Its files and its page are complete, the page opens in
//! headless chromium without an error, and bad input is refused by name.

mod browser;
mod cli;

use cli::{arg, assert_fails_naming, aurl, scratch, succeed};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/gap")
        .join(name)
}

#[test]
fn two_engines_datasets_compare_into_files_and_a_page_that_opens() {
    let out = scratch("gap", "engines");
    let (a, b) = (fixture("mujoco"), fixture("rapier"));
    let printed = succeed(&["gap", arg(&a), arg(&b), "--out", arg(&out), "--jobs", "2"]);
    // The same seed draws the same actions on both engines.
    assert!(
        printed.contains("actions paired: 2 (2 exactly"),
        "{printed}"
    );
    assert!(printed.contains("in Table 2's terms"), "{printed}");
    assert!(printed.contains("(Table 2, Random)"), "{printed}");
    let gap: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("gap.json")).unwrap()).unwrap();
    assert_eq!(gap["task"], "rattling");
    assert_eq!(gap["pairs"].as_array().unwrap().len(), 2 * 2 * 2);
    assert_eq!(gap["a"]["backend"], "mujoco");
    assert_eq!(gap["b"]["backend"], "rapier");
    for side in ["a", "b"] {
        assert!(
            gap[side]["repeats"]["std"].as_f64().unwrap() > 0.0,
            "{side}"
        );
    }
    let clips = std::fs::read_to_string(out.join("clips.csv")).unwrap();
    assert_eq!(clips.lines().count(), 1 + 4 + 4);
    let pairs = std::fs::read_to_string(out.join("pairs.csv")).unwrap();
    assert_eq!(pairs.lines().count(), 1 + 8);
    // One worker or two, the figures are the same to the bit: sums run in one order.
    let alone = scratch("gap", "engines-one-job");
    succeed(&["gap", arg(&a), arg(&b), "--out", arg(&alone), "--jobs", "1"]);
    for file in ["gap.json", "clips.csv", "pairs.csv"] {
        assert!(
            std::fs::read(out.join(file)).unwrap() == std::fs::read(alone.join(file)).unwrap(),
            "{file} differs between one worker and two"
        );
    }
    let _ = std::fs::remove_dir_all(&alone);

    let page = out.join("index.html");
    let referenced = browser::assert_references_exist(&page);
    assert!(referenced > 20, "{referenced} references");
    let html = std::fs::read_to_string(&page).unwrap();
    for section in [
        "Each side's scale",
        "Table 2's terms",
        "Per clip",
        "Paired examples",
    ] {
        assert!(html.contains(section), "{section}");
    }
    if let Some(chromium) = browser::chromium() {
        let (seen, errors) = browser::open_in_browser(&chromium, &page);
        assert!(errors.is_empty(), "errors in the browser: {errors:#?}");
        assert!(seen["images"].as_u64().unwrap() >= 10, "{seen}");
        // Three examples, each with both sounds.
        assert_eq!(seen["audio"].as_u64().unwrap(), 6, "{seen}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_aurl_recordings_import_compares_with_a_simulated_collection() {
    let imported = scratch("gap", "imported");
    succeed(&[
        "dataset",
        "import-aurl",
        arg(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/tests/fixtures/aurl/rattling")),
        arg(&imported),
        "--task",
        "rattling",
    ]);
    let printed = succeed(&["gap", arg(&imported), arg(&fixture("mujoco"))]);
    // Independent collections: every action paired with its nearest, none exactly.
    assert!(printed.contains("(0 exactly"), "{printed}");
    assert!(printed.contains("aurl-recordings"), "{printed}");
    let _ = std::fs::remove_dir_all(&imported);
}

/// The learner's view: a model trained on A (here the simulator's defaults) scored on A's and
/// on B's (the same actions, another sound) test splits.
#[test]
fn a_model_trained_on_one_side_is_scored_on_both_test_splits() {
    let dir = scratch("gap", "learner");
    std::fs::create_dir_all(&dir).unwrap();
    let louder = dir.join("louder.toml");
    std::fs::write(&louder, "[sensor]\nfull_scale_velocity_m_s = 0.1\n").unwrap();
    let (a, b, model, out) = (
        dir.join("a"),
        dir.join("b"),
        dir.join("sup"),
        dir.join("gap"),
    );
    for (data, sound) in [(&a, None), (&b, Some(&louder))] {
        let mut words = vec![
            "collect",
            "--task",
            "rattling",
            "--actions",
            "6",
            "--repeats",
            "2",
            "--seed",
            "4",
            "--out",
            arg(data),
        ];
        if let Some(s) = sound {
            words.extend(["--sound", arg(s)]);
        }
        succeed(&words);
        succeed(&["dataset", "split", arg(data), "--test-actions", "2"]);
    }
    let train = cli::supervised_args(&a, &model);
    succeed(&train.iter().map(String::as_str).collect::<Vec<_>>());
    let given = format!("sup={}", arg(&model));
    let printed = succeed(&[
        "gap",
        arg(&a),
        arg(&b),
        "--out",
        arg(&out),
        "--model",
        &given,
    ]);
    assert_eq!(
        printed.matches("the learner: sup on").count(),
        2,
        "{printed}"
    );
    let learner: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("learner.json")).unwrap()).unwrap();
    let rows = learner.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        assert_eq!(row["test_episodes"], 4, "{row}");
        assert!(row["mse"].as_f64().is_some_and(f64::is_finite), "{row}");
    }
    // In-domain, the score is the evaluation's own.
    let own: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.join("result.json")).unwrap()).unwrap();
    let in_domain = rows[0]["mse"].as_f64().unwrap();
    assert!(
        (in_domain - own["mse"].as_f64().unwrap()).abs() < 1e-6,
        "{in_domain} {own}"
    );
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("The learner's view"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_dataset_or_two_tasks_are_refused_by_name() {
    let missing = scratch("gap", "missing");
    let o = aurl(["gap", arg(&missing), arg(&fixture("mujoco"))]);
    assert_fails_naming(&o, "a missing dataset", &[arg(&missing)]);
    let shaking = scratch("gap", "shaking");
    succeed(&[
        "collect",
        "--task",
        "shaking",
        "--actions",
        "2",
        "--repeats",
        "2",
        "--out",
        arg(&shaking),
    ]);
    let o = aurl(["gap", arg(&shaking), arg(&fixture("mujoco"))]);
    assert_fails_naming(&o, "two tasks", &["shaking", "rattling", "one task"]);
    let _ = std::fs::remove_dir_all(&shaking);
}
