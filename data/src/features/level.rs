//! How much louder one microphone heard a moment than the other, in the features a learner
//! sees: the spatial cue of the two-microphone tasks (where on the board a strike landed). A
//! time difference under a millisecond is invisible at a 14.5 ms hop; a level difference is
//! what the mel features can carry, so this is how the simulation's cue is checked.

use super::{Extractor, FeatureError};
use aurl_gym::Audio;

impl Extractor {
    /// The first channel's level over the second's in these features over `duration` seconds
    /// from `from` (seconds into the clip), dB: each mel band's energy over those frames, as a
    /// ratio, averaged over the bands. Averaged in dB rather than summed in energy, because a
    /// learner standardises each band: a quiet band's cue counts as much as a loud one's.
    pub fn level_difference_db(
        &self,
        audio: &Audio,
        from: f64,
        duration: f64,
    ) -> Result<f64, FeatureError> {
        if audio.channels.len() < 2 {
            return Err(FeatureError::Input(format!(
                "a level difference needs two microphones; the recording has {}",
                audio.channels.len()
            )));
        }
        if !(from.is_finite() && duration.is_finite() && from >= 0.0 && duration > 0.0) {
            return Err(FeatureError::Input(format!(
                "a level difference over {duration} s from {from} s: both must be finite, the \
                 start 0 or more and the duration more than 0"
            )));
        }
        let features = self.extract(audio)?;
        let [_, mels, frames] = self.shape();
        let hop = self.preset.stft.hop as f64 / f64::from(self.preset.rate);
        let start = (from / hop) as usize;
        if start >= frames {
            return Err(FeatureError::Input(format!(
                "a level difference from {from} s: the features end at {:.3} s",
                frames as f64 * hop
            )));
        }
        let end = (start + (duration / hop).ceil() as usize).clamp(start + 1, frames);
        let log = self.preset.log_floor.is_some();
        let energy = |c: usize, m: usize| -> f64 {
            features[(c * mels + m) * frames + start..(c * mels + m) * frames + end]
                .iter()
                .map(|&v| {
                    if log {
                        f64::from(v).exp()
                    } else {
                        f64::from(v)
                    }
                })
                .sum()
        };
        // A band silent on both channels (below the smallest energy a 16-bit clip can hold)
        // says nothing: equal.
        let floor = 1e-30;
        Ok((0..mels)
            .map(|m| 10.0 * (energy(0, m).max(floor) / energy(1, m).max(floor)).log10())
            .sum::<f64>()
            / mels as f64)
    }
}

#[cfg(test)]
mod tests {
    use crate::features::{Extractor, FeatureError, Preset};
    use aurl_gym::{Audio, TaskId};

    fn clip(gains: [f32; 2]) -> Audio {
        let noise: Vec<f32> = (0..176_400u32)
            .map(|k| ((k.wrapping_mul(2_654_435_761) >> 8) as f32 / 16_777_216.0) - 0.5)
            .collect();
        Audio {
            sample_rate: 44_100,
            channel_names: vec!["a".into(), "b".into()],
            channels: gains
                .iter()
                .map(|g| noise.iter().map(|x| g * x).collect())
                .collect(),
        }
    }

    /// Twice the amplitude is +6.02 dB in every band, whatever the preset's scale.
    #[test]
    fn twice_the_amplitude_is_six_decibels() {
        let task = TaskId::Swatting.spec();
        for preset in [Preset::paper(), Preset::reference_code()] {
            let x = Extractor::new(&preset, &task, 44_100);
            let db = x.level_difference_db(&clip([0.2, 0.1]), 1.0, 0.05).unwrap();
            assert!(
                (db - 20.0 * 2f64.log10()).abs() < 1e-3,
                "{}: {db}",
                preset.name
            );
            let db = x.level_difference_db(&clip([0.1, 0.1]), 1.0, 0.05).unwrap();
            assert!(db.abs() < 1e-9, "{}: {db}", preset.name);
        }
    }

    #[test]
    fn bad_requests_name_what_is_wrong() {
        let task = TaskId::Swatting.spec();
        let x = Extractor::new(&Preset::paper(), &task, 44_100);
        let err = |r: Result<f64, FeatureError>| r.unwrap_err().to_string();
        let mut one = clip([0.1, 0.1]);
        one.channels.pop();
        assert!(err(x.level_difference_db(&one, 1.0, 0.05)).contains("two microphones"));
        assert!(err(x.level_difference_db(&clip([0.1, 0.1]), f64::NAN, 0.05)).contains("finite"));
        assert!(err(x.level_difference_db(&clip([0.1, 0.1]), 9.0, 0.05)).contains("features end"));
    }
}
