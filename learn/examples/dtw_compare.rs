//! The envelope-DTW distance against dtaidistance (C), timed in the same run on the same
//! series: the envelope lengths of a 4 s clip (344 frames at hop 128, 1375 at the swatting
//! task's hop 32). Prints both distances (they must agree) and both times.
//!
//!     cargo run --release -p aurl-learn --example dtw_compare -- /path/to/python
//!
//! The Python needs numpy and dtaidistance (`pip install dtaidistance numpy`).

use aurl_learn::similarity::dtw;
use std::io::Write;
use std::process::Command;
use std::time::Instant;

const PYTHON: &str = r#"
import json, sys, time
import numpy as np
from dtaidistance import dtw
cases = json.load(open(sys.argv[1]))
out = []
for a, b, reps in cases:
    a = np.array(a, dtype=np.float64); b = np.array(b, dtype=np.float64)
    best = 1e9
    for _ in range(reps):
        t = time.perf_counter(); d = dtw.distance(a, b, use_c=True); best = min(best, time.perf_counter() - t)
    out.append([d, best])
print(json.dumps(out))
"#;

/// A spiky, envelope-like series from a fixed linear congruential sequence.
fn series(n: usize, seed: u64) -> Vec<f32> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32).powi(8)
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let python = std::env::args().nth(1).unwrap_or_else(|| "python3".into());
    let cases: Vec<(Vec<f32>, Vec<f32>, usize)> = vec![
        (series(344, 1), series(344, 2), 50),
        (series(1375, 3), series(1375, 4), 10),
    ];
    let mut rust = Vec::new();
    for (a, b, reps) in &cases {
        let mut best = f64::MAX;
        let mut d = 0.0;
        for _ in 0..*reps {
            let t = Instant::now();
            d = std::hint::black_box(dtw(a, b));
            best = best.min(t.elapsed().as_secs_f64());
        }
        rust.push((d, best));
    }
    let path = std::env::temp_dir().join("aurl-dtw-compare.json");
    let json: Vec<(Vec<f64>, Vec<f64>, usize)> = cases
        .iter()
        .map(|(a, b, r)| {
            (
                a.iter().map(|&x| f64::from(x)).collect(),
                b.iter().map(|&x| f64::from(x)).collect(),
                *r,
            )
        })
        .collect();
    std::fs::File::create(&path)?.write_all(serde_json::to_string(&json)?.as_bytes())?;
    let output = Command::new(&python)
        .args(["-c", PYTHON])
        .arg(&path)
        .output()
        .map_err(|e| format!("{python}: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "{python} could not run dtaidistance (pip install dtaidistance numpy): {}",
            String::from_utf8_lossy(&output.stderr)
        )
        .into());
    }
    let reference: Vec<(f64, f64)> = serde_json::from_slice(&output.stdout)?;
    println!("| series | aurl | dtaidistance (C) | dtaidistance / aurl | distances |");
    println!("|---|---|---|---|---|");
    for (((a, _, _), (d, t)), (rd, rt)) in cases.iter().zip(&rust).zip(&reference) {
        println!(
            "| {0} x {0} | {1:.3} ms | {2:.3} ms | {3:.2}x | {d:.6} / {rd:.6} |",
            a.len(),
            t * 1e3,
            rt * 1e3,
            rt / t
        );
    }
    Ok(())
}
