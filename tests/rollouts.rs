//! Table 2's rollouts on a small simulated dataset (shaking, 24 actions x 3 repeats, 8 held
//! out): the scale is the repeats' (a rollout of each desired recording's own action scores
//! like one more repeat, near 0), a random train action scores worse, the oracle's nearest
//! train action in between, and the search on a small budget finds actions that sound closer
//! than random ones; every figure in `rollouts.csv` is recomputed from the sounds the
//! stage wrote; the same command again runs nothing and changes nothing; predictions that do
//! not fit the dataset are refused, naming why.

mod cli;

use aurl_learn::similarity::{RepeatStats, audio_distance};
use cli::{assert_fails_naming, aurl, scratch, succeed as run};
use std::path::Path;

/// 24 shaking actions x 3 repeats collected into `dir` by `seed`, 8 of them held out.
fn collect_and_split(dir: &str, seed: &str) {
    run(&[
        "collect",
        "--task",
        "shaking",
        "--actions",
        "24",
        "--repeats",
        "3",
        "--seed",
        seed,
        "--jobs",
        "2",
        "--out",
        dir,
    ]);
    run(&["dataset", "split", dir, "--test-actions", "8"]);
}

/// `rollouts.csv`'s rows as (method, episode, distance, normalised).
fn rows(dir: &Path) -> Vec<(String, usize, f64, f64)> {
    let text = std::fs::read_to_string(dir.join("rollouts.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (d, n) = (col("distance"), col("normalised"));
    lines
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            (
                c[0].to_string(),
                c[1].parse().unwrap(),
                c[d].parse().unwrap(),
                c[n].parse().unwrap(),
            )
        })
        .collect()
}

fn mean_of(rows: &[(String, usize, f64, f64)], method: &str) -> f64 {
    let v: Vec<f64> = rows.iter().filter(|r| r.0 == method).map(|r| r.3).collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn rollouts_score_on_the_repeats_scale_and_resume_without_rerunning() {
    let root = scratch("rollouts", "small");
    std::fs::create_dir_all(&root).unwrap();
    let p = |name: &str| root.join(name).display().to_string();
    let data = p("shaking");
    collect_and_split(&data, "5");
    for method in ["random", "oracle"] {
        run(&[
            "baseline",
            method,
            "--dataset",
            &data,
            "--out",
            &p(method),
            "--preset",
            "reference-code",
        ]);
    }
    // Search on a small budget: two generations of eight candidates per desired sound.
    let search = [
        "search",
        "--dataset",
        &data,
        "--out",
        &p("search"),
        "--budget",
        "16",
        "--population",
        "8",
        "--jobs",
        "2",
    ];
    println!("{}", run(&search));
    let found = std::fs::read(Path::new(&p("search")).join("predictions.csv")).unwrap();
    run(&search);
    assert_eq!(
        std::fs::read(Path::new(&p("search")).join("predictions.csv")).unwrap(),
        found,
        "a finished search resumes to the same actions"
    );
    let out = p("rollouts");
    let args = [
        "rollout",
        "--dataset",
        &data,
        "--method",
        &p("random"),
        "--method",
        &format!("nearest={}", p("oracle")),
        "--method",
        &p("search"),
        "--out",
        &out,
        "--jobs",
        "2",
    ];
    println!("{}", run(&args));
    let out = Path::new(&out);
    let table = rows(out);
    assert_eq!(
        table.len(),
        4 * 24,
        "random, nearest, search and truth x 24 test episodes"
    );

    // The scale: the repeats of the test actions, as the library computes it.
    let repeats: RepeatStats =
        serde_json::from_str(&std::fs::read_to_string(out.join("repeats.json")).unwrap()).unwrap();
    assert_eq!(repeats.pairs, 8 * 3, "3 pairs per test action");
    let (truth, random, nearest) = (
        mean_of(&table, "truth"),
        mean_of(&table, "random"),
        mean_of(&table, "nearest"),
    );
    assert!(
        truth.abs() < 1.0,
        "the true action scores like a repeat: {truth}"
    );
    assert!(random > truth + 1.0, "random {random} vs truth {truth}");
    assert!(nearest < random, "nearest {nearest} vs random {random}");
    let search = mean_of(&table, "search");
    assert!(search < random, "search {search} vs random {random}");

    // Every figure again from the files: the produced sound against the desired recording.
    let spec = aurl_gym::TaskId::Shaking.spec();
    for (method, episode, distance, normalised) in &table {
        let produced =
            aurl_gym::read_wav(&out.join(method).join(format!("{episode:06}.wav"))).unwrap();
        let desired = aurl_gym::read_wav(
            &Path::new(&data)
                .join("episodes")
                .join(format!("{episode:06}.wav")),
        )
        .unwrap();
        let again = audio_distance(&produced, &desired, &spec).unwrap();
        assert!(
            (again - distance).abs() <= 1e-9 * distance.max(1.0),
            "{method} {episode}"
        );
        let scaled = (distance - repeats.mean) / repeats.std;
        assert!((scaled - normalised).abs() < 1e-9, "{method} {episode}");
    }

    // Again: nothing runs, nothing changes.
    let csv = std::fs::read(out.join("rollouts.csv")).unwrap();
    let wav = out.join("random").join(format!("{:06}.wav", table[0].1));
    let written = std::fs::metadata(&wav).unwrap().modified().unwrap();
    run(&args);
    assert_eq!(std::fs::read(out.join("rollouts.csv")).unwrap(), csv);
    assert_eq!(
        std::fs::metadata(&wav).unwrap().modified().unwrap(),
        written
    );

    // Another dataset's rollouts into the same directory are refused, not mixed in.
    let other = p("other");
    collect_and_split(&other, "6");
    run(&[
        "baseline",
        "random",
        "--dataset",
        &other,
        "--out",
        &p("other-random"),
        "--preset",
        "reference-code",
    ]);
    let o = aurl([
        "rollout",
        "--dataset",
        &other,
        "--method",
        &p("other-random"),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_fails_naming(
        &o,
        "another dataset's rollouts",
        &["another dataset or backend"],
    );
    // Predictions made on one dataset do not pass for another's of the same shape.
    let o = aurl([
        "rollout",
        "--dataset",
        &other,
        "--method",
        &p("random"),
        "--out",
        &p("crossed"),
    ]);
    assert_fails_naming(
        &o,
        "predictions of another dataset",
        &["not the one this dataset recorded"],
    );

    // Predictions that do not fit: a row short, an action outside the space, no file.
    let csv = std::fs::read_to_string(Path::new(&p("random")).join("predictions.csv")).unwrap();
    let short: Vec<&str> = csv.lines().take(csv.lines().count() - 1).collect();
    let short_path = root.join("short.csv");
    std::fs::write(&short_path, short.join("\n") + "\n").unwrap();
    let o = aurl([
        "rollout",
        "--dataset",
        &data,
        "--method",
        &format!("short={}", short_path.display()),
        "--out",
        &p("bad"),
    ]);
    assert_fails_naming(
        &o,
        "a row short",
        &["short", "not this dataset's test split", "1 of its 24"],
    );
    let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    cells[6] = "99".into(); // predicted_elbow_vel
    lines[1] = cells.join(",");
    let wild = root.join("wild.csv");
    std::fs::write(&wild, lines.join("\n") + "\n").unwrap();
    let o = aurl([
        "rollout",
        "--dataset",
        &data,
        "--method",
        &format!("wild={}", wild.display()),
        "--out",
        &p("bad"),
    ]);
    assert_fails_naming(
        &o,
        "an action outside the space",
        &["wild", "episode", "elbow_vel"],
    );
    let o = aurl([
        "rollout",
        "--dataset",
        &data,
        "--method",
        &p("nowhere"),
        "--out",
        &p("bad"),
    ]);
    assert_fails_naming(&o, "no predictions", &["nowhere", "No such file"]);
    let _ = std::fs::remove_dir_all(&root);
}
