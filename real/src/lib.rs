//! aurl-real: the UR10 over RTDE, URScript and the dashboard, and contact-microphone capture.
//! It implements `aurl_gym::RobotBackend` for the real robot; filled in by the real-robot issue.
