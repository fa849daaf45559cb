//! The dashboard's reply parser and the secondary interface's program reader on arbitrary
//! bytes: a reply, a program or an error, never a panic.
#![no_main]

use aurl_real::dashboard::{Command, UserConsent, check_greeting};
use aurl_real::secondary::read_program;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for line in text.lines() {
        let _ = check_greeting(line);
        for command in [
            Command::PowerOn,
            Command::RobotMode,
            Command::SafetyMode,
            Command::SafetyStatus,
            Command::ProgramState,
            Command::Running,
            Command::PolyscopeVersion,
            Command::IsInRemoteControl,
            Command::UnlockProtectiveStop(UserConsent::given_explicitly()),
        ] {
            let _ = command.parse_reply(line);
        }
    }
    let mut reader = std::io::Cursor::new(data);
    while let Ok(Some(_)) = read_program(&mut reader) {}
});
