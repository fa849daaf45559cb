//! `aurl robot`: the real UR10. `check` reads what the controller says about itself (software,
//! modes, safety state, one RTDE package of its joints) and how loud the microphones are, and
//! moves nothing. `power-on`, `brake-release` and `unlock-protective-stop` are the dashboard's
//! commands, each only when a person asks for it by name.

use anyhow::{Context, Result};
use aurl_real::check::{Address, check};
use aurl_real::dashboard::{Command, DashboardClient, UserConsent};
use clap::{Args, Subcommand};
use std::time::Duration;

#[derive(Args)]
pub struct RobotArgs {
    #[command(subcommand)]
    command: RobotCommand,
}

#[derive(Subcommand)]
enum RobotCommand {
    /// Connects to the controller's dashboard and RTDE and reports versions, modes and safety
    /// state; moves nothing and changes nothing.
    Check {
        /// The controller's address (an emulated controller's too).
        #[arg(long)]
        host: String,
        /// RTDE's port.
        #[arg(long, default_value_t = aurl_real::rtde::RTDE_PORT)]
        rtde_port: u16,
        /// The dashboard server's port.
        #[arg(long, default_value_t = aurl_real::dashboard::DASHBOARD_PORT)]
        dashboard_port: u16,
        /// How long each reply may take, s.
        #[arg(long, default_value_t = 2.0)]
        timeout_s: f64,
        /// Also listen to the microphones (`twin[:PORT]`, `file:PATH` or a sound card's name)
        /// and report each channel's level.
        #[arg(long)]
        audio: Option<String>,
        /// How long to listen, s.
        #[arg(long, default_value_t = 1.0)]
        listen_s: f64,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Powers the arm on (the brakes stay engaged).
    PowerOn(DashboardArgs),
    /// Releases the brakes of a powered arm: it may move slightly as they let go.
    BrakeRelease(DashboardArgs),
    /// Clears a protective stop, once you have seen what the arm met and made the cell safe.
    UnlockProtectiveStop {
        #[command(flatten)]
        dashboard: DashboardArgs,
        /// Says that you have looked at the cell and it is safe to move again; required.
        #[arg(long)]
        the_cell_is_clear: bool,
    },
}

#[derive(Args)]
struct DashboardArgs {
    /// The controller's address.
    #[arg(long)]
    host: String,
    /// The dashboard server's port.
    #[arg(long, default_value_t = aurl_real::dashboard::DASHBOARD_PORT)]
    dashboard_port: u16,
}

fn dashboard_command(args: &DashboardArgs, command: Command) -> Result<()> {
    let mut d = DashboardClient::connect(
        (args.host.as_str(), args.dashboard_port),
        Duration::from_secs(2),
    )
    .with_context(|| format!("the dashboard at {}", args.host))?;
    let reply = d.send(&command)?;
    println!("{}: {reply:?}", args.host);
    Ok(())
}

pub fn run(args: RobotArgs) -> Result<()> {
    match args.command {
        RobotCommand::PowerOn(d) => dashboard_command(&d, Command::PowerOn),
        RobotCommand::BrakeRelease(d) => dashboard_command(&d, Command::BrakeRelease),
        RobotCommand::UnlockProtectiveStop {
            dashboard,
            the_cell_is_clear,
        } => {
            anyhow::ensure!(
                the_cell_is_clear,
                "unlocking a protective stop lets the arm move again: look at what it met, make the cell safe, then rerun with --the-cell-is-clear"
            );
            dashboard_command(
                &dashboard,
                Command::UnlockProtectiveStop(UserConsent::given_explicitly()),
            )
        }
        RobotCommand::Check {
            host,
            rtde_port,
            dashboard_port,
            timeout_s,
            audio,
            listen_s,
            json,
        } => {
            anyhow::ensure!(
                listen_s.is_finite() && listen_s > 0.0 && listen_s <= 60.0,
                "--listen-s {listen_s}: between 0 and 60 s"
            );
            anyhow::ensure!(
                timeout_s.is_finite() && timeout_s > 0.0 && timeout_s <= 600.0,
                "--timeout-s {timeout_s}: between 0 and 600 s"
            );
            let address = Address {
                host: host.clone(),
                rtde_port,
                dashboard_port,
            };
            let report = check(&address, Duration::from_secs_f64(timeout_s))
                .with_context(|| format!("checking the controller at {host}"))?;
            let levels = match &audio {
                Some(text) => {
                    let mut source = super::backend::parse_audio(text)?
                        .open(&host, Duration::from_secs_f64(timeout_s))
                        .with_context(|| format!("opening the microphones ({text})"))?;
                    Some(aurl_real::audio::levels(source.as_mut(), listen_s)?)
                }
                None => None,
            };
            if json {
                let mut value = serde_json::to_value(&report)?;
                value["microphones"] = serde_json::to_value(&levels)?;
                println!("{}", serde_json::to_string_pretty(&value)?);
                return Ok(());
            }
            println!("controller at {host}: {}", report.software);
            println!(
                "  RTDE protocol {}, controller {}.{}.{} build {}, {} Hz",
                report.rtde_protocol,
                report.controller_version[0],
                report.controller_version[1],
                report.controller_version[2],
                report.controller_version[3],
                report.controller_rate_hz
            );
            println!(
                "  robot mode {}, safety mode {}, remote control {}, program {}",
                report.robot_mode,
                report.safety_mode,
                report
                    .remote_control
                    .map_or("(a CB3 has none)".to_string(), |r| r.to_string()),
                if report.program_playing {
                    "playing"
                } else {
                    "stopped"
                }
            );
            println!("  joints {:.4?} rad", report.actual_q);
            match &report.blocked_by {
                Some(why) => println!("  the arm cannot move: {why}"),
                None => println!("  the arm could move"),
            }
            for l in levels.iter().flatten() {
                println!(
                    "  microphone {}: peak {:.1} dBFS, rms {:.1} dBFS over {listen_s} s",
                    l.channel, l.peak_dbfs, l.rms_dbfs
                );
            }
            Ok(())
        }
    }
}
