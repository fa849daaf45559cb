//! The dashboard's reply parser on arbitrary lines, for every command: a reply or an error that
//! names the command, never a panic; and what the server really says parses the same with the
//! line endings a socket may leave on it.

use aurl_real::dashboard::{Command, Reply, RobotMode, UserConsent, check_greeting};
use proptest::prelude::*;

fn commands() -> Vec<Command> {
    vec![
        Command::PowerOn,
        Command::PowerOff,
        Command::BrakeRelease,
        Command::Stop,
        Command::RobotMode,
        Command::SafetyMode,
        Command::SafetyStatus,
        Command::ProgramState,
        Command::Running,
        Command::PolyscopeVersion,
        Command::IsInRemoteControl,
        Command::CloseSafetyPopup,
        Command::UnlockProtectiveStop(UserConsent::given_explicitly()),
        Command::Quit,
    ]
}

proptest! {
    #[test]
    fn arbitrary_lines_are_replies_or_errors_naming_the_command(line in "\\PC{0,80}") {
        for command in commands() {
            match command.parse_reply(&line) {
                Ok(_) => {}
                Err(e) => {
                    let name = command.line().trim_end();
                    prop_assert!(e.to_string().contains(name), "{e}");
                }
            }
        }
        let _ = check_greeting(&line);
    }

    #[test]
    fn line_endings_do_not_change_a_reply(ending in prop_oneof![Just(""), Just("\n"), Just("\r\n")]) {
        let line = format!("Robotmode: IDLE{ending}");
        prop_assert_eq!(Command::RobotMode.parse_reply(&line), Ok(Reply::RobotMode(RobotMode::Idle)));
    }
}
