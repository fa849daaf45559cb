//! `--sound FILE` as a user gives it: an override changes the simulated sound and is recorded
//! in the dataset it makes (so resuming with another is refused), an override that restates
//! the defaults changes no byte, and a mistake in the file, or one given to a robot, is refused
//! by name before anything runs.

mod cli;

use cli::{arg, assert_fails_naming, aurl, scratch, succeed};
use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file.to_str().unwrap().to_string()
}

#[test]
fn an_override_changes_the_sound_and_the_dataset_says_so() {
    let dir = scratch("sound-override", "listen");
    let louder = write(
        &dir,
        "louder.toml",
        "[sensor]\nfull_scale_velocity_m_s = 0.115\n",
    );
    // The rattle's own value (assets/ur10_urdf/sound/rattling.toml), restated.
    let same = write(
        &dir,
        "same.toml",
        "[sensor]\nfull_scale_velocity_m_s = 0.23\n",
    );
    let clip = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let mut args = vec![
            "listen", "--task", "rattling", "--random", "--seed", "3", "-o",
        ];
        args.push(arg(&out));
        args.extend(extra);
        succeed(&args);
        std::fs::read(out).unwrap()
    };
    let plain = clip("plain.wav", &[]);
    assert_eq!(clip("same.wav", &["--sound", &same]), plain);
    assert_ne!(clip("louder.wav", &["--sound", &louder]), plain);

    let data = dir.join("data");
    let collect = |sound: &str| {
        aurl([
            "collect",
            "--task",
            "rattling",
            "--actions",
            "1",
            "--repeats",
            "1",
            "--out",
            arg(&data),
            "--sound",
            sound,
        ])
    };
    let o = collect(&louder);
    assert!(o.status.success(), "{}", cli::text(&o));
    let metadata: serde_json::Value =
        serde_json::from_slice(&std::fs::read(data.join("dataset.json")).unwrap()).unwrap();
    let recorded = &metadata["backend_settings"]["sound"]["params"]["sensor"];
    assert_eq!(recorded["full_scale_velocity_m_s"], 0.115, "{metadata}");
    // Resuming the collection with other sound is another dataset.
    assert_fails_naming(&collect(&same), "another override", &["backend_settings"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_mistaken_override_or_one_for_a_robot_is_refused_by_name() {
    let dir = scratch("sound-override", "mistakes");
    let typo = write(
        &dir,
        "typo.toml",
        "[[structure]]\nname = \"shell\"\nthicknes_m = 0.003\n",
    );
    let o = aurl([
        "listen",
        "--task",
        "rattling",
        "--random",
        "-o",
        arg(&dir.join("x.wav")),
        "--sound",
        &typo,
    ]);
    assert_fails_naming(&o, "a misspelt field", &["thicknes_m", "typo.toml"]);
    let missing = dir.join("missing.toml");
    let o = aurl([
        "sim",
        "--task",
        "rattling",
        "--random",
        "--sound",
        arg(&missing),
    ]);
    assert_fails_naming(&o, "a missing file", &["missing.toml"]);
    let fine = write(&dir, "fine.toml", "[sensor]\nnoise_floor_dbfs = -70.0\n");
    let o = aurl([
        "collect",
        "--task",
        "rattling",
        "--actions",
        "1",
        "--out",
        arg(&dir.join("robot")),
        "--backend",
        "ur10",
        "--host",
        "127.0.0.1",
        "--sound",
        &fine,
    ]);
    assert_fails_naming(&o, "an override for a robot", &["--sound", "robot"]);
    assert!(!dir.join("robot").exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(&dir);
}
