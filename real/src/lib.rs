//! aurl-real: the UR10 over RTDE, URScript and the dashboard, and contact-microphone capture.
//! The real robot's `aurl_gym::RobotBackend` is built here, from the bottom up. So far: the RTDE protocol
//! ([`rtde`]), its encoding and decoding both ways, and the dashboard's commands and replies
//! ([`dashboard`]).

pub mod dashboard;
pub mod rtde;
