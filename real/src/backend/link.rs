//! The RTDE link of the real backend: a reader thread that keeps the controller's state as it
//! streams (joints, targets, modes, runtime state, each with the controller's timestamp and
//! when it arrived), maps the host's clock onto the controller's, and feeds the watchdog's
//! input register with every package, so that the arm stops when this process dies or the
//! link breaks.

use super::RealError;
use crate::audio::ClockMap;
use crate::rtde::{ClientError, Received, Recipe, RtdeClient, Value};
use aurl_gym::robot::JointVector;
use std::collections::VecDeque;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::Instant;

/// The outputs the backend reads, in this order.
pub const OUTPUTS: [&str; 8] = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "target_q",
    "target_qd",
    "robot_mode",
    "safety_mode",
    "runtime_state",
];

/// One package of the controller's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Controller time, s.
    pub t: f64,
    pub q: JointVector,
    pub qd: JointVector,
    pub q_target: JointVector,
    pub qd_target: JointVector,
    pub robot_mode: i32,
    pub safety_mode: i32,
    pub runtime_state: u32,
}

impl State {
    fn from_values(values: &[Value]) -> Result<State, String> {
        let double = |i: usize| match values.get(i) {
            Some(Value::Double(x)) => Ok(*x),
            other => Err(format!("{} is {other:?}", OUTPUTS[i])),
        };
        let vector = |i: usize| match values.get(i) {
            Some(Value::Vector6d(x)) => Ok(*x),
            other => Err(format!("{} is {other:?}", OUTPUTS[i])),
        };
        let int = |i: usize| match values.get(i) {
            Some(Value::Int32(x)) => Ok(*x),
            other => Err(format!("{} is {other:?}", OUTPUTS[i])),
        };
        let runtime = match values.get(7) {
            Some(Value::Uint32(x)) => *x,
            other => return Err(format!("runtime_state is {other:?}")),
        };
        let state = State {
            t: double(0)?,
            q: vector(1)?,
            qd: vector(2)?,
            q_target: vector(3)?,
            qd_target: vector(4)?,
            robot_mode: int(5)?,
            safety_mode: int(6)?,
            runtime_state: runtime,
        };
        let finite = state.t.is_finite()
            && [state.q, state.qd, state.q_target, state.qd_target]
                .iter()
                .all(|v| v.iter().all(|x| x.is_finite()));
        if !finite {
            return Err(format!(
                "a package that is not all finite numbers: {state:?}"
            ));
        }
        Ok(state)
    }
}

/// The most packages kept: two minutes at 500 Hz.
const KEEP: usize = 60_000;

#[derive(Default)]
pub(crate) struct Log {
    pub(crate) states: VecDeque<State>,
    pub(crate) error: Option<String>,
    pub(crate) last_arrival: Option<Instant>,
}

pub(crate) struct Link {
    pub(crate) log: Arc<Mutex<Log>>,
    pub(crate) clock: Arc<Mutex<ClockMap>>,
    pub(crate) rate_hz: f64,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// What a poisoned lock of the link means: the reader thread panicked while it held the log or
/// the clock, so the link is gone (a broken link, which stops the arm, never a panic).
const READER_PANICKED: &str = "a thread panicked while holding the RTDE link's state";

impl Link {
    /// The RTDE log; a poisoned lock is a broken link.
    pub(crate) fn log(&self) -> Result<MutexGuard<'_, Log>, RealError> {
        self.log
            .lock()
            .map_err(|_| RealError::Link(READER_PANICKED.into()))
    }

    /// The controller-to-host clock map as it is now; a poisoned lock is a broken link.
    pub(crate) fn clock(&self) -> Result<ClockMap, RealError> {
        self.clock
            .lock()
            .map(|c| c.clone())
            .map_err(|_| RealError::Link(READER_PANICKED.into()))
    }

    /// Sets up the recipes on `client`, starts streaming and the reader.
    pub(crate) fn start(
        mut client: RtdeClient<TcpStream>,
        watchdog_field: &str,
    ) -> Result<Link, ClientError> {
        let rate_hz = client.controller_rate();
        client.setup_outputs(&OUTPUTS, rate_hz)?;
        let inputs: Recipe = client.setup_inputs(&[watchdog_field])?;
        client.start()?;
        let log = Arc::new(Mutex::new(Log::default()));
        let clock = Arc::new(Mutex::new(ClockMap::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (log, clock, stop) = (Arc::clone(&log), Arc::clone(&clock), Arc::clone(&stop));
            std::thread::Builder::new()
                .name("aurl-rtde".into())
                .spawn(move || read(client, inputs, &log, &clock, &stop))
                .map_err(ClientError::Io)?
        };
        Ok(Link {
            log,
            clock,
            rate_hz,
            stop,
            thread: Some(thread),
        })
    }
}

fn read(
    mut client: RtdeClient<TcpStream>,
    inputs: Recipe,
    log: &Mutex<Log>,
    clock: &Mutex<ClockMap>,
    stop: &AtomicBool,
) {
    let mut beat: i32 = 0;
    // The reader is the locks' one writer: a lock another thread poisoned (a panic while it
    // read) still holds whole states, so the reader recovers it and goes on.
    let log_of = || log.lock().unwrap_or_else(PoisonError::into_inner);
    let fail = |why: String| log_of().error = Some(why);
    while !stop.load(Ordering::Relaxed) {
        match client.receive() {
            Ok(Received::Data(values)) => {
                let arrival = Instant::now();
                let state = match State::from_values(&values) {
                    Ok(s) => s,
                    Err(why) => return fail(format!("malformed RTDE state: {why}")),
                };
                clock
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .observe(state.t, arrival);
                {
                    let mut l = log_of();
                    l.last_arrival = Some(arrival);
                    // A package the controller sent twice, or out of order, is not a new state.
                    if l.states.back().is_none_or(|b| state.t > b.t) {
                        l.states.push_back(state);
                        if l.states.len() > KEEP {
                            l.states.pop_front();
                        }
                    }
                }
                beat = beat.wrapping_add(1);
                if let Err(e) = client.send(&inputs, &[Value::Int32(beat)]) {
                    return fail(format!("feeding the watchdog: {e}"));
                }
            }
            Ok(Received::Text(t)) => tracing::info!("controller: {}", t.message),
            Err(e) => return fail(e.to_string()),
        }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
