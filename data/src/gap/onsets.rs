//! The strikes a clip lets one hear: onsets of sound energy, found the same way on a simulated
//! and a recorded clip, since a robot's recording has no contact log to count from.
//!
//! The clip's level is its energy summed over microphones in frames of [`FRAME_S`], every half
//! frame. A strike is heard where the level rises [`RISE_DB`] above the trough before it (the
//! lowest level since the sound last peaked), at least [`MIN_GAP_S`] after the last strike, and where the level is loud enough to be sound
//! rather than noise: [`ABOVE_FLOOR_DB`] over the clip's floor (its 10th percentile frame) and
//! within [`BELOW_PEAK_DB`] of its loudest frame. A rattle's beads that strike within a frame
//! of each other are one strike here, as they are to the ear; a strike that rings on at a
//! constant level is one.

use aurl_gym::Audio;

/// The analysis frame, s (its hop is half of it).
pub const FRAME_S: f64 = 0.004;
/// How far a strike's level rises over the trough before it, dB.
pub const RISE_DB: f64 = 9.0;
/// The shortest time between two strikes, s.
pub const MIN_GAP_S: f64 = 0.015;
/// How far above the clip's floor a strike must be, dB.
pub const ABOVE_FLOOR_DB: f64 = 15.0;
/// How far below the clip's loudest frame a strike may be, dB.
pub const BELOW_PEAK_DB: f64 = 50.0;
/// The level of digital silence, dB re full scale (as a dataset's `peak_dbfs` writes it).
pub const SILENCE_DB: f64 = -200.0;

/// The clip's level over time: frame start times (s) and levels (dB re full scale, energy
/// summed over microphones).
pub fn levels(audio: &Audio) -> (Vec<f64>, Vec<f64>) {
    let rate = f64::from(audio.sample_rate);
    let frame = ((FRAME_S * rate).round() as usize).max(2);
    let hop = frame / 2;
    let len = audio.len();
    let mut times = Vec::new();
    let mut db = Vec::new();
    let mut start = 0;
    while start < len {
        let end = (start + frame).min(len);
        let energy: f64 = audio
            .channels
            .iter()
            .map(|c| {
                c[start..end]
                    .iter()
                    .map(|&x| f64::from(x) * f64::from(x))
                    .sum::<f64>()
                    / (end - start) as f64
            })
            .sum();
        times.push(start as f64 / rate);
        db.push(to_db(energy));
        start += hop;
    }
    (times, db)
}

/// `10 log10(energy)`, [`SILENCE_DB`] for none.
pub fn to_db(energy: f64) -> f64 {
    if energy > 0.0 {
        (10.0 * energy.log10()).max(SILENCE_DB)
    } else {
        SILENCE_DB
    }
}

/// The times of the strikes heard in `audio`, s from the clip's start, in order.
pub fn strikes(audio: &Audio) -> Vec<f64> {
    let (times, db) = levels(audio);
    if db.is_empty() {
        return Vec::new();
    }
    let mut sorted = db.clone();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted[sorted.len() / 10];
    let peak = sorted[sorted.len() - 1];
    if peak <= SILENCE_DB {
        return Vec::new();
    }
    let loud_enough = (floor + ABOVE_FLOOR_DB).max(peak - BELOW_PEAK_DB);
    let mut onsets: Vec<f64> = Vec::new();
    // The loudest level since the last strike, and the lowest since that loudest: a strike
    // still rising or ringing on never rises over its own trough.
    let (mut top, mut trough) = (db[0], db[0]);
    for (&t, &level) in times.iter().zip(&db) {
        let apart = onsets.last().is_none_or(|&last| t - last >= MIN_GAP_S);
        if level >= loud_enough && level - trough >= RISE_DB && apart {
            onsets.push(t);
            (top, trough) = (level, level);
        } else if level > top {
            (top, trough) = (level, level);
        } else {
            trough = trough.min(level);
        }
    }
    onsets
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: u32 = 44_100;

    /// Decaying 2 kHz bursts starting at `onsets` (s), of amplitude `amplitudes`, over a noise
    /// floor at -90 dB, on `channels` microphones.
    fn bursts(onsets: &[f64], amplitudes: &[f32], decay_per_s: f64, channels: usize) -> Audio {
        let len = 2 * RATE as usize;
        let mut signal = vec![0.0f32; len];
        let mut noise = 0x2545_f491_4f6c_dd1du64;
        for (n, s) in signal.iter_mut().enumerate() {
            noise ^= noise << 13;
            noise ^= noise >> 7;
            noise ^= noise << 17;
            *s = 3e-5 * ((noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5) as f32;
            let t = n as f64 / f64::from(RATE);
            for (&onset, &a) in onsets.iter().zip(amplitudes) {
                if t >= onset {
                    let u = t - onset;
                    *s += a
                        * ((-decay_per_s * u).exp() * (std::f64::consts::TAU * 2000.0 * u).sin())
                            as f32;
                }
            }
        }
        Audio {
            sample_rate: RATE,
            channel_names: vec![String::new(); channels],
            channels: vec![signal; channels],
        }
    }

    #[test]
    fn each_strike_is_found_within_a_frame_of_its_onset() {
        let onsets = [0.1, 0.45, 0.5, 1.2];
        let audio = bursts(&onsets, &[0.5, 0.2, 0.4, 0.05], 40.0, 2);
        let found = strikes(&audio);
        assert_eq!(found.len(), onsets.len(), "{found:?}");
        for (f, o) in found.iter().zip(&onsets) {
            assert!((f - o).abs() <= FRAME_S, "found {f} for an onset at {o}");
        }
    }

    #[test]
    fn strikes_closer_than_the_gap_are_one_and_ringing_adds_none() {
        // Two onsets 5 ms apart are one strike; a slowly decaying one rings on as none.
        let audio = bursts(&[0.2, 0.205], &[0.3, 0.3], 2.0, 1);
        assert_eq!(strikes(&audio).len(), 1);
    }

    #[test]
    fn a_strike_far_below_the_loudest_is_not_heard_and_silence_has_none() {
        // 60 dB below the first strike: within the noise's reach of nothing a learner hears.
        let audio = bursts(&[0.2, 1.0], &[0.5, 0.0005], 40.0, 1);
        assert_eq!(strikes(&audio), strikes(&bursts(&[0.2], &[0.5], 40.0, 1)));
        let silent = Audio {
            sample_rate: RATE,
            channel_names: vec![String::new()],
            channels: vec![vec![0.0; 10_000]],
        };
        assert!(strikes(&silent).is_empty());
        assert_eq!(levels(&silent).1[0], SILENCE_DB);
    }
}
