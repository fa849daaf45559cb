//! aurl-gym: the vocabulary every other aurl crate speaks.
//!
//! - [`Space`]: boxes of actions with integer dimensions.
//! - [`TaskSpec`]: the five dynamic tasks of AuRL, defined once, as data.
//! - [`primitive`]: action vector -> [`Trajectory`] of `speedj` rows, the one definition of the
//!   motion primitives, shared by the simulator and the real robot.
//! - [`RobotBackend`] and [`Episode`]: what a backend (simulated or real) does with a trajectory.
//! - [`Env`]: gymnasium's reset/step shape over any backend.
//! - [`ur`]: the UR controller's motion semantics, its force stop, the faults that end an
//!   episode, and the URScript a motion becomes, shared by every backend.
//! - [`variation`]: domain randomisation as data: what is drawn per episode, and the draws.
//! - [`frames`]: pictures of an episode from a backend's camera, at the times asked.
//! - [`wav`]: [`Audio`] to and from WAV files, atomically.
//!
//! This crate depends on nothing else of aurl; the arrows point into it.

pub mod assets;
pub mod backend;
pub mod contact_grouping;
pub mod env;
pub mod episode;
pub mod frames;
pub mod primitive;
pub mod robot;
pub mod space;
pub mod task;
pub mod ur;
pub mod variation;
pub mod wav;

pub use assets::Assets;
pub use backend::{BackendFailure, RobotBackend};
pub use env::{Env, EnvError, Info, Observation, SAMPLE_RATE, Step, TaskEnv};
pub use episode::{
    Audio, ContactEvents, ContactSample, ContactSummary, Episode, Impact, JointLog, JointSample,
    LATE_STRIKE_S, SustainedContact, Timing,
};
pub use frames::{FilmError, FrameRequest, Frames};
pub use primitive::{Movej, SpeedjRow, Trajectory, trajectory};
pub use robot::{JOINT_NAMES, JointVector, RobotLimits, UR10_CB3};
pub use space::{Space, SpaceError};
pub use task::{TaskId, TaskSpec, Tool, UnknownTask};
pub use ur::Fault;
pub use variation::{Draws, Variation, VaryError};
pub use wav::{
    WavError, WavFormat, WavInfo, decode_wav, encode_wav, probe_wav, read_wav, read_wav_with,
    wav_file_bytes, write_atomic, write_atomic_unsynced, write_wav,
};

/// The value of a unit-variant enum named `name`, by the names its serde attributes give: the
/// one spelling of those names, shared by configuration files and the command line. The error
/// names the value and the choices (serde's "unknown variant `x`, expected one of ...").
pub fn parse_name<T: serde::de::DeserializeOwned>(name: &str) -> Result<T, String> {
    use serde::de::IntoDeserializer;
    let name: serde::de::value::StrDeserializer<'_, serde::de::value::Error> =
        name.into_deserializer();
    T::deserialize(name).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::WavFormat;

    /// Names and aliases parse by serde's spelling; a wrong one is refused naming itself and
    /// the choices.
    #[test]
    fn names_parse_by_serde_s_spelling_and_a_wrong_one_names_the_choices() {
        for (name, format) in [
            ("pcm16", WavFormat::Pcm16),
            ("i16", WavFormat::Pcm16),
            ("f32", WavFormat::F32),
            ("float", WavFormat::F32),
        ] {
            assert_eq!(name.parse::<WavFormat>(), Ok(format), "{name}");
        }
        let err = "pcm24".parse::<WavFormat>().unwrap_err();
        assert!(
            err.contains("pcm24") && err.contains("pcm16") && err.contains("f32"),
            "{err}"
        );
    }
}
