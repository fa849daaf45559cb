//! The controller's secondary interface (TCP port 30002), which runs a URScript program sent to
//! it. aurl sends only the subset `aurl_gym::ur::urscript` writes, and checks each program by
//! parsing it before it goes: a program the emulated controller would refuse never reaches a
//! real one. The emulated controller reads programs with [`read_program`].

use aurl_gym::ur::{Program, ScriptError, parse};
use std::io::{BufRead, Write};
use thiserror::Error;

pub const SECONDARY_PORT: u16 = 30002;
/// The longest program either end handles, bytes: an episode's is a few hundred.
pub const MAX_PROGRAM_BYTES: usize = 64 * 1024;

#[derive(Debug, Error)]
pub enum SecondaryError {
    #[error("URScript: {0}")]
    Script(#[from] ScriptError),
    #[error("secondary interface: {0}")]
    Io(#[from] std::io::Error),
    #[error("a program of more than {MAX_PROGRAM_BYTES} bytes")]
    TooLong,
    #[error("the connection closed before the program's end")]
    Truncated,
}

/// Checks `script` and sends it; returns what the controller will run.
pub fn send_program(stream: &mut impl Write, script: &str) -> Result<Program, SecondaryError> {
    // With the newline it may add: what the reader at the other end counts.
    if script.len() + usize::from(!script.ends_with('\n')) > MAX_PROGRAM_BYTES {
        return Err(SecondaryError::TooLong);
    }
    let program = parse(script)?;
    stream.write_all(script.as_bytes())?;
    if !script.ends_with('\n') {
        stream.write_all(b"\n")?;
    }
    stream.flush()?;
    Ok(program)
}

/// Reads one program, up to its `end` at column 0, and parses it: what the emulated controller
/// runs, or the controller's kind of refusal. `None` once the client has closed between
/// programs.
pub fn read_program<R: BufRead>(reader: &mut R) -> Result<Option<Program>, SecondaryError> {
    let mut script = String::new();
    loop {
        let mut line = String::new();
        let n = std::io::Read::take(&mut *reader, (MAX_PROGRAM_BYTES + 1 - script.len()) as u64)
            .read_line(&mut line)?;
        if n == 0 {
            return if script.trim().is_empty() {
                Ok(None)
            } else {
                Err(SecondaryError::Truncated)
            };
        }
        script.push_str(&line);
        if script.len() > MAX_PROGRAM_BYTES {
            return Err(SecondaryError::TooLong);
        }
        if line.trim_end_matches(['\r', '\n']) == "end" {
            return Ok(Some(parse(&script)?));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::ur::{Watchdog, episode_script, reset_script};
    use aurl_gym::{TaskId, trajectory};
    use std::io::Cursor;

    /// What is sent is what is read at the other end, program after program.
    #[test]
    fn programs_sent_are_programs_read() {
        let spec = TaskId::Rattling.spec();
        let t = trajectory(&spec, &spec.action_space.center()).unwrap();
        let w = Watchdog {
            register: 24,
            frequency_hz: 10.0,
        };
        let mut wire = Vec::new();
        let reset = send_program(&mut wire, &reset_script(&spec).unwrap()).unwrap();
        let episode = send_program(&mut wire, &episode_script(&t, Some(&w)).unwrap()).unwrap();
        let mut reader = Cursor::new(wire);
        assert_eq!(read_program(&mut reader).unwrap(), Some(reset));
        assert_eq!(read_program(&mut reader).unwrap(), Some(episode));
        assert_eq!(read_program(&mut reader).unwrap(), None);
    }

    #[test]
    fn nothing_outside_the_subset_is_sent_and_a_cut_program_is_refused() {
        let mut wire = Vec::new();
        let err = send_program(&mut wire, "def p():\n  popup(\"hi\")\nend\n").unwrap_err();
        assert!(matches!(err, SecondaryError::Script(_)), "{err}");
        assert!(wire.is_empty(), "a refused program is not sent");
        let mut cut = Cursor::new(b"def p():\n  stopj(1.0)\n".to_vec());
        assert!(matches!(
            read_program(&mut cut),
            Err(SecondaryError::Truncated)
        ));
        let mut long =
            Cursor::new(format!("def p():\n{}", "  sync()\n".repeat(10_000)).into_bytes());
        assert!(matches!(
            read_program(&mut long),
            Err(SecondaryError::TooLong)
        ));
    }
}
