//! The controller's side of RTDE, for the emulated controller: negotiation (version 2, and 1
//! where configured), the controller's version, output and input recipes checked against the
//! fields the emulation offers (`NOT_FOUND` for the rest, as the real controller answers),
//! start and pause, and a data package of the output recipe every controller period, in real
//! time. What the values are is a [`StateSource`]'s business: the simulator behind the twin.

use super::value::FieldType;
use super::{Framer, Recipe, Reply, Request, RtdeError, Value, Version};
use std::collections::BTreeMap;
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum ServerError {
    #[error("RTDE server: {0}")]
    Protocol(#[from] RtdeError),
    #[error("RTDE server connection: {0}")]
    Io(#[from] std::io::Error),
    /// The state source gave a value of another type than its field's.
    #[error("RTDE server: the emulated state: {0}")]
    State(String),
}

/// The fields an emulation offers, by name, with their types.
#[derive(Clone, Debug, Default)]
pub struct FieldTable {
    pub outputs: BTreeMap<String, FieldType>,
    pub inputs: BTreeMap<String, FieldType>,
}

impl FieldTable {
    /// What a CB3 offers of the fields aurl reads and writes: the joints' actual and target
    /// state, the TCP pose, the robot's and safety system's modes, the runtime state, the
    /// speed scaling and the general-purpose registers 24-47 of external clients.
    pub fn cb3() -> Self {
        let mut t = FieldTable::default();
        for (name, ty) in [
            ("timestamp", FieldType::Double),
            ("actual_q", FieldType::Vector6d),
            ("actual_qd", FieldType::Vector6d),
            ("target_q", FieldType::Vector6d),
            ("target_qd", FieldType::Vector6d),
            ("target_qdd", FieldType::Vector6d),
            ("actual_TCP_pose", FieldType::Vector6d),
            ("actual_TCP_force", FieldType::Vector6d),
            ("speed_scaling", FieldType::Double),
            ("robot_mode", FieldType::Int32),
            ("safety_mode", FieldType::Int32),
            ("runtime_state", FieldType::Uint32),
        ] {
            t.outputs.insert(name.into(), ty);
        }
        for k in 24..48 {
            t.outputs
                .insert(format!("output_int_register_{k}"), FieldType::Int32);
            t.outputs
                .insert(format!("output_double_register_{k}"), FieldType::Double);
            t.inputs
                .insert(format!("input_int_register_{k}"), FieldType::Int32);
            t.inputs
                .insert(format!("input_double_register_{k}"), FieldType::Double);
        }
        t
    }
}

/// Where the emulated controller's values come from and its inputs go.
pub trait StateSource: Send {
    /// Output `name` (a field of the table) at controller time `t`, s.
    fn output(&mut self, name: &str, t: f64) -> Value;
    /// The client wrote input `name`.
    fn input(&mut self, name: &str, value: Value);
    /// A package of outputs at controller time `t` is about to be read, field by field: what
    /// every field shares is computed here, once a package. Nothing by default.
    fn begin_package(&mut self, t: f64) {
        let _ = t;
    }
    /// What goes wrong with the package due at `t`, for fault injection; nothing by default.
    fn disturbance(&mut self, t: f64) -> Option<Disturbance> {
        let _ = t;
        None
    }
    /// A count that changes when every link is to close (an emulated cable pulled): a
    /// session closes once it differs from what it was when the session began.
    fn link_generation(&self) -> u64 {
        0
    }
}

/// A fault of the link an emulation injects into its stream of data packages.
#[derive(Clone, Debug, PartialEq)]
pub enum Disturbance {
    /// The package, and those after it, leave this much late: a stalled controller or network.
    Stall(Duration),
    /// These bytes go instead of the package: what a broken link or a buggy peer sends.
    Garbage(Vec<u8>),
    /// The connection closes, as when the cable is pulled.
    Disconnect,
}

/// How the emulation presents itself.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    pub controller_version: (u32, u32, u32, u32),
    /// The protocol versions it accepts.
    pub versions: Vec<u16>,
    pub rate_hz: f64,
    pub fields: FieldTable,
    /// Time zero of the controller's clock, shared by everything an emulation serves; `None`:
    /// each session's own start.
    pub epoch: Option<Instant>,
}

/// Serves one client on `stream` until it disconnects (which is not an error, whether it
/// happens while reading or while writing), or an injected [`Disturbance::Disconnect`].
pub fn serve<S: StateSource>(
    stream: TcpStream,
    config: &ServerConfig,
    source: &Arc<Mutex<S>>,
) -> Result<(), ServerError> {
    match session(stream, config, source) {
        Err(ServerError::Io(e))
            if matches!(
                e.kind(),
                ErrorKind::BrokenPipe | ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted
            ) =>
        {
            Ok(())
        }
        other => other,
    }
}

fn session<S: StateSource>(
    mut stream: TcpStream,
    config: &ServerConfig,
    source: &Arc<Mutex<S>>,
) -> Result<(), ServerError> {
    let start = config.epoch.unwrap_or_else(Instant::now);
    let generation = source.lock().expect("the state source").link_generation();
    let mut framer = Framer::new();
    let mut version = Version::V2;
    let mut outputs: Option<(Recipe, f64)> = None;
    let mut inputs: BTreeMap<u8, Recipe> = BTreeMap::new();
    let mut streaming = false;
    let mut next_send = Instant::now();
    let mut buffer = [0u8; 4096];
    let send =
        |stream: &mut TcpStream, reply: Reply, version: Version| -> Result<(), ServerError> {
            write_all_nonblocking(stream, &reply.encode(version)?)?;
            Ok(())
        };
    // Non-blocking reads, paced by sleeping: a socket's read timeout is counted in the kernel's
    // ticks (4 ms at 250 Hz), which held a 500 Hz stream to 8 ms between packages.
    stream.set_nonblocking(true)?;
    loop {
        loop {
            match stream.read(&mut buffer) {
                Ok(0) => return Ok(()),
                Ok(n) => framer.push(&buffer[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
        while let Some(package) = framer.next_package() {
            let (kind_byte, payload) = package?;
            match Request::decode(kind_byte, &payload, version)? {
                Request::ProtocolVersion(v) => {
                    let accepted = config.versions.contains(&v);
                    if accepted {
                        version = if v == 1 { Version::V1 } else { Version::V2 };
                    }
                    send(&mut stream, Reply::ProtocolVersion { accepted }, version)?;
                }
                Request::ControllerVersion => {
                    let (major, minor, bugfix, build) = config.controller_version;
                    send(
                        &mut stream,
                        Reply::ControllerVersion {
                            major,
                            minor,
                            bugfix,
                            build,
                        },
                        version,
                    )?;
                }
                Request::SetupOutputs { frequency, names } => {
                    let types: Vec<String> = names
                        .iter()
                        .map(|n| {
                            config
                                .fields
                                .outputs
                                .get(n)
                                .map_or("NOT_FOUND", |t| t.name())
                                .to_string()
                        })
                        .collect();
                    let id = (version == Version::V2).then_some(1u8);
                    // At most the controller's rate; version 1 streams at it. A frequency that
                    // is not a positive number is the client's error, not a crash.
                    let rate = frequency.unwrap_or(config.rate_hz);
                    if !(rate.is_finite() && rate >= 1e-3) {
                        return Err(RtdeError::Malformed(format!(
                            "outputs asked at {rate} Hz; a frequency is a positive number"
                        ))
                        .into());
                    }
                    if let Ok(recipe) = Recipe::from_reply(id, &names, &types) {
                        outputs = Some((recipe, rate.min(config.rate_hz)));
                    }
                    send(
                        &mut stream,
                        Reply::SetupOutputs { recipe: id, types },
                        version,
                    )?;
                }
                Request::SetupInputs { names } => {
                    let types: Vec<String> = names
                        .iter()
                        .map(|n| {
                            config
                                .fields
                                .inputs
                                .get(n)
                                .map_or("NOT_FOUND", |t| t.name())
                                .to_string()
                        })
                        .collect();
                    let id = u8::try_from(inputs.len() + 1).unwrap_or(u8::MAX);
                    if let Ok(recipe) = Recipe::from_reply(Some(id), &names, &types) {
                        inputs.insert(id, recipe);
                    }
                    send(
                        &mut stream,
                        Reply::SetupInputs { recipe: id, types },
                        version,
                    )?;
                }
                Request::Start => {
                    streaming = outputs.is_some();
                    next_send = Instant::now();
                    send(&mut stream, Reply::Started(streaming), version)?;
                }
                Request::Pause => {
                    streaming = false;
                    send(&mut stream, Reply::Paused(true), version)?;
                }
                Request::Data { recipe, payload } => {
                    let r = inputs.get(&recipe).ok_or_else(|| {
                        RtdeError::Malformed(format!(
                            "inputs for recipe {recipe}, which was never set up"
                        ))
                    })?;
                    let values = r.decode(&payload)?;
                    let mut s = source.lock().expect("the state source");
                    for ((name, _), v) in r.fields.iter().zip(values) {
                        s.input(name, v);
                    }
                }
                Request::Text(t) => tracing::info!("client says: {}", t.message),
            }
        }
        if streaming
            && Instant::now() >= next_send
            && let Some((recipe, rate)) = &outputs
        {
            let mut t = start.elapsed().as_secs_f64();
            let disturbance = {
                let mut s = source.lock().expect("the state source");
                if s.link_generation() != generation {
                    Some(Disturbance::Disconnect)
                } else {
                    s.disturbance(t)
                }
            };
            match disturbance {
                Some(Disturbance::Stall(d)) => {
                    std::thread::sleep(d);
                    t = start.elapsed().as_secs_f64();
                }
                Some(Disturbance::Garbage(bytes)) => {
                    // Instead of this period's package.
                    write_all_nonblocking(&mut stream, &bytes)?;
                    next_send += Duration::from_secs_f64(1.0 / rate);
                    continue;
                }
                Some(Disturbance::Disconnect) => return Ok(()),
                None => {}
            }
            let values: Vec<Value> = {
                let mut s = source.lock().expect("the state source");
                s.begin_package(t);
                recipe
                    .fields
                    .iter()
                    .map(|(name, _)| s.output(name, t))
                    .collect()
            };
            let payload = recipe
                .encode(&values)
                .map_err(|e| ServerError::State(e.to_string()))?;
            send(
                &mut stream,
                Reply::Data {
                    recipe: recipe.id,
                    payload,
                },
                version,
            )?;
            // On the controller's clock: a late package does not shift the ones after it; more
            // than a period behind, the schedule restarts from now, as the controller skips what
            // it could not send.
            next_send += Duration::from_secs_f64(1.0 / rate);
            if next_send < Instant::now() {
                next_send = Instant::now();
            }
        }
        // Until the next package is due, or a while when idle; requests wait at most that.
        let now = Instant::now();
        let until = if streaming {
            next_send.min(now + Duration::from_millis(1))
        } else {
            now + Duration::from_millis(2)
        };
        std::thread::sleep(until.saturating_duration_since(now));
    }
}

/// Writes all of `bytes` to a non-blocking stream, waiting out a full send buffer.
fn write_all_nonblocking(stream: &mut TcpStream, mut bytes: &[u8]) -> std::io::Result<()> {
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(0) => return Err(ErrorKind::WriteZero.into()),
            Ok(n) => bytes = &bytes[n..],
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                std::thread::sleep(Duration::from_micros(200));
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}
