//! The cell's third-person camera, rendered headless on EGL (Mesa's llvmpipe on a plain CPU):
//! filming an episode changes nothing the robot or its microphones do; the frames show the arm
//! moving over a still cell, the same pictures every time; `aurl sim --video` writes an
//! animated WebP of the clip, and `aurl listen --video` the same beside its WAV; `aurl collect
//! --frames` stores frames that `verify` checks, a resume remakes and a merge carries; what
//! cannot film is refused by name.

mod cli;
mod common;

use aurl_gym::{FrameRequest, RobotBackend, TaskId};
use aurl_learn::dataset::{FrameSpec, Layout, read_frames, read_manifest, read_metadata};
use aurl_sim::{SimBackend, SimConfig};
use cli::{arg, aurl, renders_here, scratch, succeed, text, tree};
use std::path::Path;

/// The share of pixels that differ between two frames by more than a few levels.
fn changed(a: &[u8], b: &[u8]) -> f64 {
    let pixels = a.len() / 3;
    let moved = a
        .chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| p.iter().zip(*q).any(|(x, y)| x.abs_diff(*y) > 8))
        .count();
    moved as f64 / pixels as f64
}

#[test]
fn filming_changes_nothing_the_robot_or_its_microphones_do_and_shows_the_arm_move() {
    if !renders_here() {
        return;
    }
    let spec = TaskId::Swatting.spec();
    let action = [0.2, 1.5, 3.0];
    let mut plain = SimBackend::new(SimConfig::default());
    let unfilmed = common::run(&mut plain, &spec, &action, 3);
    let (w, h) = (96, 72);
    let request = FrameRequest::spaced(w, h, 5, spec.clip_seconds).unwrap();
    let mut camera = SimBackend::new(SimConfig::default());
    camera.film(Some(&request)).unwrap();
    let filmed = common::run(&mut camera, &spec, &action, 3);
    assert!(unfilmed.frames.is_none());
    assert_eq!(filmed.audio, unfilmed.audio, "the sound");
    assert_eq!(filmed.joints, unfilmed.joints, "the arm's motion");
    assert_eq!(filmed.contacts, unfilmed.contacts, "the contacts");
    let frames = filmed.frames.as_ref().expect("frames");
    assert_eq!((frames.width, frames.height), (w, h));
    assert_eq!(frames.times, [0.0, 1.0, 2.0, 3.0, 4.0]);
    assert!(frames.rgb.iter().all(|f| f.len() == (w * h * 3) as usize));
    // The swing moves the arm across the picture; the floor's corner stays as it was.
    let (first, last) = (&frames.rgb[0], &frames.rgb[4]);
    let moved = changed(first, last);
    assert!(moved > 0.01, "{:.4} of the pixels changed", moved);
    let corner = |f: &[u8]| f[((h - 2) * w * 3 + 2 * 3) as usize..][..3].to_vec();
    assert_eq!(corner(first), corner(last), "the floor");
    assert!(
        changed(first, &vec![0; first.len()]) > 0.3,
        "a picture, not a black frame"
    );
    // The same episode filmed again: the same pictures.
    let again = common::run(&mut camera, &spec, &action, 3);
    assert_eq!(again.frames.as_ref(), Some(frames));
    // Films no more once told so.
    camera.film(None).unwrap();
    assert!(common::run(&mut camera, &spec, &action, 3).frames.is_none());
}

#[test]
fn aurl_sim_writes_the_clip_as_an_animated_webp_and_refuses_what_cannot_film() {
    if !renders_here() {
        return;
    }
    let dir = scratch("film", "video");
    std::fs::create_dir_all(&dir).unwrap();
    let video = dir.join("v.webp");
    let o = aurl([
        "sim",
        "--task",
        "swatting",
        "--random",
        "--video",
        video.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let bytes = std::fs::read(&video).unwrap();
    let decoded: Vec<_> = webp_animation::Decoder::new(&bytes)
        .unwrap()
        .into_iter()
        .collect();
    // 4 s at 25 frames a second: each picture shown for whole frames of 40 ms (libwebp
    // shows a picture the same as the one before as one, for longer), to the clip's end.
    assert!(decoded.len() > 10, "{} pictures", decoded.len());
    let mut last = 0;
    for frame in &decoded {
        assert_eq!(frame.dimensions(), (320, 240));
        let t = frame.timestamp();
        assert!(t > last && t % 40 == 0, "a picture ending at {t} ms");
        last = t;
    }
    assert_eq!(last, 4000);
    // `aurl listen` writes the same episode's sound and video.
    let (wav, webp) = (dir.join("l.wav"), dir.join("l.webp"));
    let o = aurl([
        "listen",
        "--task",
        "swatting",
        "--random",
        "-o",
        wav.to_str().unwrap(),
        "--video",
        webp.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(wav.is_file());
    let listened = std::fs::read(&webp).unwrap();
    assert_eq!(listened, bytes, "the same episode's video");
    let refused = |args: &[&str], says: &str| {
        let o = aurl(args);
        assert!(!o.status.success(), "{args:?}");
        assert!(text(&o).contains(says), "{says}: {}", text(&o));
    };
    let path = dir.join("w.webp");
    let path = path.to_str().unwrap();
    refused(
        &[
            "sim",
            "--task",
            "swatting",
            "--random",
            "--backend",
            "rapier",
            "--video",
            path,
        ],
        "rapier has no camera",
    );
    refused(
        &[
            "sim",
            "--task",
            "swatting",
            "--random",
            "--video",
            path,
            "--video-size",
            "1000x20",
        ],
        "the cell's offscreen buffer is 640x480",
    );
    refused(
        &[
            "sim", "--task", "swatting", "--random", "--video", path, "--fps", "0",
        ],
        "0 frames a second",
    );
    assert!(!dir.join("w.webp").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `aurl collect ... --frames 3 --frame-size 64x48` of two swatting actions, twice each, into
/// `out`, with `extra` words.
fn collect_filmed(out: &Path, extra: &[&str]) -> std::process::Output {
    collect_sized(out, "64x48", extra)
}

/// [`collect_filmed`] with frames of `size`.
fn collect_sized(out: &Path, size: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "collect",
        "--task",
        "swatting",
        "--actions",
        "2",
        "--repeats",
        "2",
        "--seed",
        "5",
        "--jobs",
        "1",
        "--frames",
        "3",
        "--frame-size",
        size,
        "--out",
        arg(out),
    ];
    args.extend_from_slice(extra);
    aurl(args)
}

#[test]
fn aurl_collect_stores_frames_that_verify_checks_a_resume_remakes_and_a_merge_carries() {
    if !renders_here() {
        return;
    }
    let whole = scratch("film", "frames");
    let o = collect_filmed(&whole, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(succeed(&["dataset", "verify", arg(&whole)]).contains("4 of 4 episodes good"));
    let layout = Layout::new(&whole);
    let metadata = read_metadata(&layout).unwrap();
    let spec = FrameSpec {
        count: 3,
        width: 64,
        height: 48,
    };
    assert_eq!(metadata.frames, Some(spec));
    let rows = read_manifest(&layout, &metadata).unwrap();
    for row in &rows {
        let names: Vec<&str> = row.frames.iter().map(|f| f.file.as_str()).collect();
        assert_eq!(
            names,
            (0..3)
                .map(|k| Layout::frame_name(row.episode, k))
                .collect::<Vec<_>>()
        );
        // Start, middle and end of the clip: the swing moves the arm between them.
        let rgb = read_frames(&layout, &spec, row).unwrap();
        assert!(rgb.iter().all(|f| f.len() == 64 * 48 * 3));
        assert!(changed(&rgb[0], &rgb[1]) > 0.005, "episode {}", row.episode);
    }
    // The same action's repeats start from the same pose: their first frames agree.
    let first = |e: usize| read_frames(&layout, &spec, &rows[e]).unwrap().remove(0);
    assert!(changed(&first(0), &first(1)) < 0.001);
    let clean = tree(&whole);

    // A damaged frame: verify names it, the same command records its episode again, and the
    // directory ends as it was.
    let damaged = layout.frame(2, 1);
    std::fs::write(&damaged, b"not a picture").unwrap();
    let report = aurl(["dataset", "verify", arg(&whole)]);
    assert!(!report.status.success());
    assert!(
        text(&report).contains(&format!("{}: checksum", damaged.display())),
        "{}",
        text(&report)
    );
    let o = collect_filmed(&whole, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("recorded again, being damaged: 1 episodes"),
        "{}",
        text(&o)
    );
    assert_eq!(tree(&whole), clean, "the resumed directory's bytes");
    // A missing frame the same.
    std::fs::remove_file(layout.frame(3, 0)).unwrap();
    assert!(collect_filmed(&whole, &[]).status.success());
    assert_eq!(tree(&whole), clean);

    // A frame no episode has is reported; so is a dataset resumed with other frames.
    let stray = layout.frame(0, 3);
    std::fs::copy(layout.frame(0, 2), &stray).unwrap();
    let report = aurl(["dataset", "verify", arg(&whole)]);
    assert!(
        text(&report).contains(&format!("{}: belongs to no episode", stray.display())),
        "{}",
        text(&report)
    );
    std::fs::remove_file(&stray).unwrap();
    let other = collect_sized(&whole, "32x24", &[]);
    assert!(!other.status.success());
    assert!(
        text(&other).contains("a different dataset (frames)"),
        "{}",
        text(&other)
    );

    // Two shards merged: the frames travel with their episodes.
    let (a, b, merged) = (
        scratch("film", "shard-a"),
        scratch("film", "shard-b"),
        scratch("film", "merged"),
    );
    for (dir, shard) in [(&a, "0/2"), (&b, "1/2")] {
        assert!(collect_filmed(dir, &["--shard", shard]).status.success());
    }
    succeed(&["dataset", "merge", arg(&a), arg(&b), "--out", arg(&merged)]);
    let frames_of = |dir: &Path| {
        tree(dir)
            .into_iter()
            .filter(|(name, _)| name.ends_with(".png"))
            .collect::<Vec<_>>()
    };
    assert_eq!(frames_of(&merged).len(), 12);
    assert_eq!(frames_of(&merged), frames_of(&whole));

    // A backend without a camera is refused before anything is written.
    let rapier = scratch("film", "frames-rapier");
    let o = collect_filmed(&rapier, &["--backend", "rapier"]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("--frames: rapier has no camera"),
        "{}",
        text(&o)
    );
    assert!(!rapier.join("dataset.json").exists());
    for d in [whole, a, b, merged, rapier] {
        let _ = std::fs::remove_dir_all(d);
    }
}
