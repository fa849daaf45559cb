//! Edited descriptions are outside input (`--assets DIR` reads a user's copy): every one of
//! thousands of damaged copies of the shipped files reads or is refused with an error that
//! names the file, and none panics. The damage is seeded: cut spans, doubled spans, numbers
//! made non-finite, negative or huge, attributes and tags renamed.

use aurl_gym::{Assets, TaskId};
use aurl_scene::{Scene, SceneError, mjcf, urdf};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn damage(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut t = text.to_string();
    for _ in 0..rng.random_range(1..4) {
        let n = t.len();
        let (a, b) = {
            let a = rng.random_range(0..n);
            (a, (a + rng.random_range(1..40)).min(n))
        };
        // Edits stay on character boundaries (the files are ASCII but for comments).
        if !t.is_char_boundary(a) || !t.is_char_boundary(b) {
            continue;
        }
        match rng.random_range(0..6) {
            0 => t.replace_range(a..b, ""),
            1 => {
                let span = t[a..b].to_string();
                t.insert_str(a, &span);
            }
            2 => {
                t = t.replacen(
                    "0.0",
                    ["nan", "inf", "-1e400"][rng.random_range(0..3)],
                    1 + a % 3,
                )
            }
            3 => t = t.replacen("size=\"", "size=\"-", 1 + a % 5),
            4 => t = t.replacen("type=\"", "type=\"x", 1 + a % 4),
            _ => t.insert_str(
                a,
                ["<", ">", "\"", "<body>", "</geom>", " pos=\"1 2\""][a % 6],
            ),
        }
    }
    t
}

fn read(file: &str, text: &str) -> Result<Scene, SceneError> {
    if file.ends_with(".urdf") {
        urdf::parse(text, file)
    } else {
        mjcf::parse(text, file)
    }
}

#[test]
fn damaged_descriptions_read_or_are_refused_by_name_and_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let mut refused = 0;
    let mut total = 0;
    // Every task's scene files, each once.
    let mut files: Vec<String> = TaskId::ALL
        .iter()
        .flat_map(|task| Assets::scene_paths(&task.spec()))
        .collect();
    files.sort();
    files.dedup();
    assert_eq!(files.len(), 1 + 4 + 5, "the robot, four tools, five cells");
    for file in &files {
        let file = file.as_str();
        let text = Assets::Embedded.read_text(file).unwrap();
        read(file, &text).unwrap_or_else(|e| panic!("the shipped {file}: {e}"));
        for _ in 0..300 {
            let damaged = damage(&text, &mut rng);
            total += 1;
            let outcome = std::panic::catch_unwind(|| read(file, &damaged));
            match outcome {
                Err(_) => panic!("{file}: a damaged copy panicked the reader:\n{damaged}"),
                Ok(Err(e)) => {
                    refused += 1;
                    assert!(
                        e.to_string().contains(file),
                        "{file}: the error does not name it: {e}"
                    );
                }
                Ok(Ok(scene)) => {
                    // What reads is a tree, parents first, every number finite.
                    for (b, body) in scene.bodies.iter().enumerate().skip(1) {
                        assert!(body.parent.is_some_and(|p| p < b), "{file}: body {b}");
                        assert!(
                            body.inertial.mass.is_finite() && body.inertial.mass >= 0.0,
                            "{file}: body {b}'s mass"
                        );
                    }
                }
            }
        }
    }
    eprintln!("{refused} of {total} damaged descriptions refused, the rest read");
    assert!(
        refused > total / 10,
        "the damage should break many copies: {refused} of {total}"
    );
}
