//! The emulated controller's RTDE side against the client, on loopback: a whole session
//! (negotiation, recipes, streaming on the controller's clock, inputs reaching the state), the
//! real controller's NOT_FOUND for a field it does not model, and a version-1-only controller.

use aurl_real::rtde::{
    ClientError, FieldTable, Received, RtdeClient, RtdeError, ServerConfig, StateSource, Value,
    Version, serve,
};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(Default)]
struct Clock {
    register_24: Option<i32>,
}

impl StateSource for Clock {
    fn output(&mut self, name: &str, t: f64) -> Value {
        match name {
            "timestamp" => Value::Double(t),
            "actual_q" => Value::Vector6d([t; 6]),
            "output_int_register_24" => Value::Int32(self.register_24.unwrap_or(-1)),
            _ => Value::Int32(0),
        }
    }

    fn input(&mut self, name: &str, value: Value) {
        if let ("input_int_register_24", Value::Int32(v)) = (name, value) {
            self.register_24 = Some(v);
        }
    }
}

fn controller(versions: Vec<u16>) -> (u16, Arc<Mutex<Clock>>, std::thread::JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let state = Arc::new(Mutex::new(Clock::default()));
    let shared = state.clone();
    let handle = std::thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        let config = ServerConfig {
            controller_version: (3, 15, 7, 106_331),
            versions,
            rate_hz: 125.0,
            fields: FieldTable::cb3(),
            epoch: None,
        };
        serve(stream, &config, &shared).unwrap();
    });
    (port, state, handle)
}

fn data(client: &mut RtdeClient<std::net::TcpStream>) -> Vec<Value> {
    loop {
        match client.receive().unwrap() {
            Received::Data(v) => return v,
            Received::Text(_) => {}
        }
    }
}

#[test]
fn a_whole_session_streams_on_the_controller_s_clock_and_takes_inputs() {
    let (port, state, server) = controller(vec![2, 1]);
    let mut client = RtdeClient::connect(("127.0.0.1", port), Duration::from_secs(2)).unwrap();
    assert_eq!(client.version(), Version::V2);
    assert_eq!(client.controller_rate(), 125.0);
    client
        .setup_outputs(&["timestamp", "actual_q", "output_int_register_24"], 125.0)
        .unwrap();
    let inputs = client.setup_inputs(&["input_int_register_24"]).unwrap();
    client.start().unwrap();
    let mut last = -1.0;
    for _ in 0..25 {
        let values = data(&mut client);
        let Value::Double(t) = values[0] else {
            panic!("{values:?}")
        };
        assert!(t > last, "timestamps rise: {t} after {last}");
        assert_eq!(values[1], Value::Vector6d([t; 6]));
        last = t;
    }
    client.send(&inputs, &[Value::Int32(42)]).unwrap();
    // The input reaches the state, and the state's echo comes back within a few packages.
    let echoed = (0..50).any(|_| data(&mut client)[2] == Value::Int32(42));
    assert!(echoed, "the register written comes back");
    assert_eq!(state.lock().unwrap().register_24, Some(42));
    client.pause().unwrap();
    drop(client);
    server.join().unwrap();
}

#[test]
fn a_field_the_emulation_does_not_model_is_not_found() {
    let (port, _, server) = controller(vec![2]);
    let mut client = RtdeClient::connect(("127.0.0.1", port), Duration::from_secs(2)).unwrap();
    match client.setup_outputs(&["timestamp", "joint_temperatures"], 125.0) {
        Err(ClientError::Protocol(RtdeError::Rejected { field, reason })) => {
            assert_eq!(
                (field.as_str(), reason.as_str()),
                ("joint_temperatures", "NOT_FOUND")
            );
        }
        other => panic!("{other:?}"),
    }
    drop(client);
    server.join().unwrap();
}

#[test]
fn a_version_1_controller_streams_without_recipe_ids() {
    let (port, _, server) = controller(vec![1]);
    let mut client = RtdeClient::connect(("127.0.0.1", port), Duration::from_secs(2)).unwrap();
    assert_eq!(client.version(), Version::V1);
    client.setup_outputs(&["timestamp"], 125.0).unwrap();
    client.start().unwrap();
    let first = data(&mut client);
    let second = data(&mut client);
    assert!(matches!((first[0], second[0]), (Value::Double(a), Value::Double(b)) if b > a));
    drop(client);
    server.join().unwrap();
}

/// A client asking for outputs at a frequency that is no frequency (0, negative, vanishing, not
/// a number) gets an error from the session, never a crash of the emulated controller.
#[test]
fn a_frequency_that_is_no_frequency_ends_the_session_with_an_error() {
    use aurl_real::rtde::{Reply, Request, frame, kind};
    use std::io::{Read, Write};
    for frequency in [0.0, -1.0, 1e-300, f64::NAN] {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let server = std::thread::spawn(move || {
            let (stream, _) = listener.accept().unwrap();
            let config = ServerConfig {
                controller_version: (3, 15, 7, 0),
                versions: vec![2],
                rate_hz: 125.0,
                fields: FieldTable::cb3(),
                epoch: None,
            };
            serve(stream, &config, &Arc::new(Mutex::new(Clock::default())))
        });
        let mut stream = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        stream
            .write_all(&Request::ProtocolVersion(2).encode(Version::V2).unwrap())
            .unwrap();
        let mut reply = [0u8; 4];
        stream.read_exact(&mut reply).unwrap();
        assert_eq!(
            Reply::decode(reply[2], &reply[3..], Version::V2).unwrap(),
            Reply::ProtocolVersion { accepted: true }
        );
        let mut payload = frequency.to_be_bytes().to_vec();
        payload.extend_from_slice(b"timestamp");
        stream
            .write_all(&frame(kind::SETUP_OUTPUTS, &payload).unwrap())
            .unwrap();
        let result = server.join().expect("the server thread must not panic");
        let err = result.expect_err("no stream at no frequency").to_string();
        assert!(err.contains("positive number"), "{frequency}: {err}");
    }
}
