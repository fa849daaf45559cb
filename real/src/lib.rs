//! aurl-real: the UR10 over RTDE, URScript and the dashboard, and contact-microphone capture.
//! The real robot's `aurl_gym::RobotBackend` is built here, from the bottom up. So far: the
//! RTDE protocol both ways, with a client and the controller's side ([`rtde`]), the dashboard's
//! commands and replies ([`dashboard`]), and programs to and from the secondary interface
//! ([`secondary`]).

pub mod check;
pub mod dashboard;
pub mod rtde;
pub mod secondary;
