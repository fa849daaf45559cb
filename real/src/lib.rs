//! aurl-real: the UR10 over RTDE, URScript and the dashboard, and contact-microphone capture.
//! It implements `aurl_gym::RobotBackend` for the real robot. So far: the RTDE protocol
//! ([`rtde`]), its encoding and decoding both ways.

pub mod rtde;
