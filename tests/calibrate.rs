//! `aurl calibrate` on identifiability: a "robot" whose sound parameters are hidden (the
//! simulator with a louder converter and a lossier board, `--sound`) is recorded, and the
//! calibration, from the task's values, must find them again: the gain within 2 % and the
//! loss factor within 5 %, the objective falling at least tenfold. Then the same command
//! resumes from its log without scoring anything again and writes the same override, a larger
//! budget goes on from the log's end, and the override is one `--sound` takes.

mod cli;

use cli::{arg, assert_fails_naming, aurl, scratch, succeed};

#[test]
fn hidden_sound_parameters_are_found_again_and_a_rerun_resumes() {
    let dir = scratch("calibrate", "hidden");
    std::fs::create_dir_all(&dir).unwrap();
    // The task's values are 0.072 m/s and 0.02 (assets/ur10_urdf/sound/).
    let (gain, loss) = (0.0432, 0.036);
    let hidden = dir.join("hidden.toml");
    std::fs::write(
        &hidden,
        format!("[sensor]\nfull_scale_velocity_m_s = {gain}\n\n[materials.plywood]\nloss_factor = {loss}\n"),
    )
    .unwrap();
    let robot = dir.join("robot");
    succeed(&[
        "collect",
        "--task",
        "striking-vertical",
        "--actions",
        "3",
        "--repeats",
        "1",
        "--seed",
        "7",
        "--sound",
        arg(&hidden),
        "--out",
        arg(&robot),
    ]);
    let fit = dir.join("fit.toml");
    let command = [
        "calibrate",
        "--task",
        "striking-vertical",
        "--to",
        arg(&robot),
        "--params",
        "gain,loss:plywood",
        "--budget",
        "40",
        "--out",
        arg(&fit),
    ];
    let printed = succeed(&command);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("fit.toml.json")).unwrap()).unwrap();
    let fitted = |name: &str| {
        report["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()["fitted"]
            .as_f64()
            .unwrap()
    };
    assert!((fitted("gain") / gain - 1.0).abs() < 0.02, "{printed}");
    assert!(
        (fitted("loss:plywood") / loss - 1.0).abs() < 0.05,
        "{printed}"
    );
    let before = report["calibration"]["before"]["objective"]
        .as_f64()
        .unwrap();
    let after = report["calibration"]["after"]["objective"]
        .as_f64()
        .unwrap();
    assert!(after * 10.0 < before, "{before} -> {after}: {printed}");
    assert_eq!(report["calibration"]["new"], 40);

    // Again: every candidate from the log, the same override.
    let written = std::fs::read(&fit).unwrap();
    let again = succeed(&command);
    assert!(again.contains("40 candidates (0 new)"), "{again}");
    assert_eq!(std::fs::read(&fit).unwrap(), written);
    // A larger budget goes on from the log; another calibration into it is refused, naming it.
    let mut more = command.to_vec();
    more[8] = "44";
    let extended = succeed(&more);
    assert!(extended.contains("44 candidates (4 new)"), "{extended}");
    let mut other = command.to_vec();
    other[6] = "gain";
    assert_fails_naming(
        &aurl(&other),
        "other parameters",
        &["fit.toml.log.jsonl", "another calibration"],
    );

    // The override is one that --sound takes.
    succeed(&[
        "listen",
        "--task",
        "striking-vertical",
        "--random",
        "--sound",
        arg(&fit),
        "-o",
        arg(&dir.join("fitted.wav")),
    ]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_parameter_the_task_lacks_or_recordings_of_another_task_are_refused_by_name() {
    let dir = scratch("calibrate", "refused");
    let data = dir.join("shaking");
    succeed(&[
        "collect",
        "--task",
        "shaking",
        "--actions",
        "1",
        "--repeats",
        "1",
        "--out",
        arg(&data),
    ]);
    let o = aurl([
        "calibrate",
        "--task",
        "striking-vertical",
        "--to",
        arg(&data),
        "--out",
        arg(&dir.join("fit.toml")),
    ]);
    assert_fails_naming(
        &o,
        "another task's recordings",
        &["shaking", "striking-vertical"],
    );
    let o = aurl([
        "calibrate",
        "--task",
        "shaking",
        "--to",
        arg(&data),
        "--params",
        "loss:steel",
        "--out",
        arg(&dir.join("fit.toml")),
    ]);
    assert_fails_naming(&o, "a parameter the task lacks", &["loss:steel", "gain"]);
    let _ = std::fs::remove_dir_all(&dir);
}
