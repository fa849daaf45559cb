//! The mel spectrogram against torchaudio's `MelSpectrogram`, on an impulse, a chirp, noise and
//! a simulated clip, for both presets (and the Slaney options), shapes included. The references
//! come from `tests/fixtures/make_mel_reference.py` (committed, so no Python is needed here),
//! computed by torchaudio in float64.

use aurl_data::features::{MelNorm, MelScale, MelSpectrogram, Preset};
use safetensors::SafeTensors;

const FIXTURE: &[u8] = include_bytes!("fixtures/mel_reference.safetensors");

fn tensor(st: &SafeTensors, name: &str) -> (Vec<usize>, Vec<f64>) {
    let view = st.tensor(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    let data = view.data();
    let values = match view.dtype() {
        safetensors::Dtype::F32 => data
            .chunks_exact(4)
            .map(|b| f64::from(f32::from_le_bytes(b.try_into().unwrap())))
            .collect(),
        safetensors::Dtype::F64 => data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
            .collect(),
        other => panic!("{name}: {other:?}"),
    };
    (view.shape().to_vec(), values)
}

/// Largest relative error over the cells above a millionth of the largest value, and the
/// largest absolute error, relative to the largest value, over the rest (numerical zeros).
fn errors(got: &[f32], want: &[f64]) -> (f64, f64) {
    let max = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (mut relative, mut floor) = (0.0f64, 0.0f64);
    for (&g, &w) in got.iter().zip(want) {
        let d = (f64::from(g) - w).abs();
        if w.abs() > 1e-6 * max {
            relative = relative.max(d / w.abs());
        } else {
            floor = floor.max(d / max);
        }
    }
    (relative, floor)
}

#[test]
fn mel_spectrograms_equal_torchaudios() {
    let st = SafeTensors::deserialize(FIXTURE).unwrap();
    let slaney = {
        let mut p = Preset::paper();
        p.mel.scale = MelScale::Slaney;
        p.mel.norm = MelNorm::Slaney;
        p
    };
    let presets = [
        ("paper", Preset::paper()),
        ("reference-code", Preset::reference_code()),
        ("slaney", slaney),
    ];
    let mut checked = 0;
    for signal in ["impulse", "chirp", "noise", "clip"] {
        let (shape, input) = tensor(&st, &format!("{signal}.input"));
        let (channels, len) = (shape[0], shape[1]);
        for (name, preset) in &presets {
            let key = format!("{signal}.{name}");
            if st.tensor(&key).is_err() {
                continue;
            }
            let (want_shape, want) = tensor(&st, &key);
            // The reference code's clip: what its 90 000 samples at 44.1 kHz become.
            let used = if signal == "clip" && *name == "reference-code" {
                22_449
            } else {
                len
            };
            let mel = MelSpectrogram::new(preset.stft, &preset.mel, preset.rate, None);
            let mut got = Vec::new();
            for c in 0..channels {
                let x: Vec<f32> = input[c * len..c * len + used]
                    .iter()
                    .map(|&v| v as f32)
                    .collect();
                got.extend(mel.compute(&x).unwrap());
            }
            assert_eq!(
                vec![channels, mel.n_mels(), mel.frames(used)],
                want_shape,
                "{key}"
            );
            let (relative, floor) = errors(&got, &want);
            eprintln!(
                "{key}: shape {want_shape:?}, max relative error {relative:.2e}, below the floor {floor:.2e}"
            );
            assert!(relative < 1e-4, "{key}: relative error {relative}");
            assert!(floor < 1e-9, "{key}: error {floor} of the largest value");
            checked += 1;
        }
    }
    assert_eq!(checked, 11);
    // The clip's shapes are the reference code's.
    assert_eq!(tensor(&st, "clip.reference-code").0, vec![2, 16, 113]);
    assert_eq!(tensor(&st, "clip.paper").0, vec![2, 16, 276]);
}
