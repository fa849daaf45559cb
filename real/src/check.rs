//! `aurl robot check`: what a controller says about itself, read without moving anything: its
//! software, the robot's and the safety system's modes, whether it takes remote commands, the
//! program state, and one RTDE package of its joints and modes.

use crate::dashboard::{self, Command, DashboardClient, Reply};
use crate::rtde::{self, Received, RtdeClient, Value};
use serde::Serialize;
use std::time::Duration;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CheckError {
    #[error(transparent)]
    Dashboard(#[from] dashboard::DashboardError),
    #[error(transparent)]
    Rtde(#[from] rtde::ClientError),
}

/// Where the controller listens.
#[derive(Clone, Debug)]
pub struct Address {
    pub host: String,
    pub rtde_port: u16,
    pub dashboard_port: u16,
}

impl Address {
    /// The controller's standard ports on `host`.
    pub fn standard(host: &str) -> Self {
        Address {
            host: host.into(),
            rtde_port: rtde::RTDE_PORT,
            dashboard_port: dashboard::DASHBOARD_PORT,
        }
    }
}

/// What the controller reported.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub software: String,
    pub robot_mode: String,
    pub safety_mode: String,
    /// `None` on a CB3, which has no remote-control mode.
    pub remote_control: Option<bool>,
    pub program_playing: bool,
    pub rtde_protocol: u8,
    pub controller_version: [u32; 4],
    pub controller_rate_hz: f64,
    /// The joints, rad, from one RTDE package.
    pub actual_q: [f64; 6],
    /// Why the arm could not move now, if it could not.
    pub blocked_by: Option<String>,
}

/// Reads the controller at `address`; moves nothing, changes nothing.
pub fn check(address: &Address, timeout: Duration) -> Result<Report, CheckError> {
    let mut d = DashboardClient::connect((address.host.as_str(), address.dashboard_port), timeout)?;
    let software = match d.send(&Command::PolyscopeVersion)? {
        Reply::Version(v) => v,
        other => format!("{other:?}"),
    };
    let robot_mode = match d.send(&Command::RobotMode)? {
        Reply::RobotMode(m) => m.name().to_string(),
        other => format!("{other:?}"),
    };
    let safety = match d.send(&Command::SafetyMode)? {
        Reply::SafetyMode(m) => m,
        other => {
            return Err(dashboard::DashboardError::Unexpected {
                command: "safetymode".into(),
                reply: format!("{other:?}"),
            }
            .into());
        }
    };
    // A CB3 does not know the command: no remote-control mode to be in.
    let remote_control = match d.send(&Command::IsInRemoteControl) {
        Ok(Reply::RemoteControl(r)) => Some(r),
        _ => None,
    };
    let program_playing = matches!(
        d.send(&Command::ProgramState)?,
        Reply::ProgramState {
            state: dashboard::ProgramState::Playing,
            ..
        }
    );
    let _ = d.send(&Command::Quit);
    let mut r = RtdeClient::connect((address.host.as_str(), address.rtde_port), timeout)?;
    // The modes came from the dashboard; RTDE is asked only for what it cannot say: the joints.
    r.setup_outputs(&["actual_q"], 10.0)?;
    r.start()?;
    let values = loop {
        if let Received::Data(v) = r.receive()? {
            break v;
        }
    };
    r.pause()?;
    let actual_q = match values.first() {
        Some(Value::Vector6d(q)) => *q,
        _ => [f64::NAN; 6],
    };
    let v = r.controller();
    Ok(Report {
        software,
        robot_mode,
        safety_mode: safety.name().to_string(),
        remote_control,
        program_playing,
        rtde_protocol: match r.version() {
            rtde::Version::V1 => 1,
            rtde::Version::V2 => 2,
        },
        controller_version: [v.major, v.minor, v.bugfix, v.build],
        controller_rate_hz: r.controller_rate(),
        actual_q,
        blocked_by: safety.fault().map(|f| f.to_string()),
    })
}
