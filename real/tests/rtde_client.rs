//! The RTDE client against a scripted controller on a loopback socket: negotiation and its
//! fall-back to version 1, recipes granted and refused, text messages between a request and its
//! reply, streaming, a connection dropped mid-stream and a controller that never answers.

use aurl_real::rtde::{
    ClientError, Framer, Level, Reply, Request, RtdeClient, RtdeError, Text, Value, Version,
};
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::thread::JoinHandle;
use std::time::Duration;

/// The controller's side of one connection, speaking through the same protocol layer.
struct Controller {
    stream: TcpStream,
    framer: Framer,
    version: Version,
}

impl Controller {
    fn expect(&mut self) -> Request {
        let mut buffer = [0u8; 4096];
        loop {
            if let Some(package) = self.framer.next_package() {
                let (kind, payload) = package.unwrap();
                return Request::decode(kind, &payload, self.version).unwrap();
            }
            let n = self.stream.read(&mut buffer).unwrap();
            assert!(n > 0, "the client hung up");
            self.framer.push(&buffer[..n]);
        }
    }

    fn reply(&mut self, reply: Reply) {
        self.stream
            .write_all(&reply.encode(self.version).unwrap())
            .unwrap();
    }

    /// Answers a version request: `accept` it or not, switching to it when accepted.
    fn negotiate(&mut self, accept: &[u16]) {
        loop {
            let Request::ProtocolVersion(v) = self.expect() else {
                panic!("negotiation first")
            };
            let yes = accept.contains(&v);
            self.reply(Reply::ProtocolVersion { accepted: yes });
            if yes {
                self.version = if v == 1 { Version::V1 } else { Version::V2 };
                break;
            }
        }
        assert_eq!(self.expect(), Request::ControllerVersion);
        self.reply(Reply::ControllerVersion {
            major: 3,
            minor: 15,
            bugfix: 7,
            build: 106_331,
        });
    }
}

fn serve(script: impl FnOnce(&mut Controller) + Send + 'static) -> (u16, JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let handle = std::thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        let mut c = Controller {
            stream,
            framer: Framer::new(),
            version: Version::V2,
        };
        script(&mut c);
    });
    (port, handle)
}

fn connect(port: u16) -> Result<RtdeClient<TcpStream>, ClientError> {
    RtdeClient::connect(("127.0.0.1", port), Duration::from_millis(500))
}

fn granted(types: &[&str]) -> Vec<String> {
    types.iter().map(|t| t.to_string()).collect()
}

#[test]
fn a_version_2_session_streams_its_recipe_and_keeps_text_messages() {
    let (port, server) = serve(|c| {
        c.negotiate(&[2]);
        match c.expect() {
            Request::SetupOutputs { frequency, names } => {
                assert_eq!(frequency, Some(125.0));
                assert_eq!(names, ["timestamp", "actual_q"]);
            }
            other => panic!("{other:?}"),
        }
        // A text message before the reply.
        c.reply(Reply::Text(Text {
            message: "a client connected".into(),
            source: "RTDE".into(),
            level: Level::Info,
        }));
        c.reply(Reply::SetupOutputs {
            recipe: Some(1),
            types: granted(&["DOUBLE", "VECTOR6D"]),
        });
        assert_eq!(c.expect(), Request::Start);
        c.reply(Reply::Started(true));
        for k in 0..10 {
            let mut payload = (k as f64 * 0.008).to_be_bytes().to_vec();
            for j in 0..6 {
                payload.extend_from_slice(&(k as f64 + j as f64 / 10.0).to_be_bytes());
            }
            c.reply(Reply::Data {
                recipe: Some(1),
                payload,
            });
        }
    });
    let mut client = connect(port).unwrap();
    assert_eq!(client.version(), Version::V2);
    assert_eq!(client.controller().major, 3);
    assert_eq!(client.controller_rate(), 125.0);
    client
        .setup_outputs(&["timestamp", "actual_q"], 125.0)
        .unwrap();
    assert_eq!(
        client.messages.len(),
        1,
        "the text message is kept, not taken for the reply"
    );
    client.start().unwrap();
    for k in 0..10 {
        match client.receive().unwrap() {
            aurl_real::rtde::Received::Data(values) => {
                assert_eq!(values[0], Value::Double(k as f64 * 0.008));
                let Value::Vector6d(q) = values[1] else {
                    panic!()
                };
                assert_eq!(q[3], k as f64 + 0.3);
            }
            other => panic!("{other:?}"),
        }
    }
    server.join().unwrap();
}

#[test]
fn a_controller_without_version_2_is_spoken_to_in_version_1() {
    let (port, server) = serve(|c| {
        c.negotiate(&[1]);
        match c.expect() {
            Request::SetupOutputs { frequency, .. } => assert_eq!(frequency, None),
            other => panic!("{other:?}"),
        }
        c.reply(Reply::SetupOutputs {
            recipe: None,
            types: granted(&["INT32"]),
        });
        assert_eq!(c.expect(), Request::Start);
        c.reply(Reply::Started(true));
        c.reply(Reply::Data {
            recipe: None,
            payload: 7i32.to_be_bytes().to_vec(),
        });
    });
    let mut client = connect(port).unwrap();
    assert_eq!(client.version(), Version::V1);
    client.setup_outputs(&["robot_mode"], 125.0).unwrap();
    client.start().unwrap();
    assert_eq!(
        client.receive().unwrap(),
        aurl_real::rtde::Received::Data(vec![Value::Int32(7)])
    );
    server.join().unwrap();
}

#[test]
fn a_field_the_controller_lacks_is_refused_by_name() {
    let (port, server) = serve(|c| {
        c.negotiate(&[2]);
        let _ = c.expect();
        c.reply(Reply::SetupOutputs {
            recipe: Some(1),
            types: granted(&["DOUBLE", "NOT_FOUND"]),
        });
    });
    let mut client = connect(port).unwrap();
    match client.setup_outputs(&["timestamp", "actual_q_typo"], 125.0) {
        Err(ClientError::Protocol(RtdeError::Rejected { field, reason })) => {
            assert_eq!(
                (field.as_str(), reason.as_str()),
                ("actual_q_typo", "NOT_FOUND")
            );
        }
        other => panic!("{other:?}"),
    }
    server.join().unwrap();
}

#[test]
fn a_connection_dropped_mid_stream_is_an_error_not_a_hang() {
    let (port, server) = serve(|c| {
        c.negotiate(&[2]);
        let _ = c.expect();
        c.reply(Reply::SetupOutputs {
            recipe: Some(1),
            types: granted(&["DOUBLE"]),
        });
        let _ = c.expect();
        c.reply(Reply::Started(true));
        c.reply(Reply::Data {
            recipe: Some(1),
            payload: 1.0f64.to_be_bytes().to_vec(),
        });
        // Half a package, then gone.
        let bytes = Reply::Data {
            recipe: Some(1),
            payload: 2.0f64.to_be_bytes().to_vec(),
        }
        .encode(Version::V2)
        .unwrap();
        c.stream.write_all(&bytes[..5]).unwrap();
    });
    let mut client = connect(port).unwrap();
    client.setup_outputs(&["timestamp"], 125.0).unwrap();
    client.start().unwrap();
    assert!(client.receive().is_ok());
    server.join().unwrap();
    let err = client.receive().unwrap_err();
    assert!(
        matches!(err, ClientError::Closed | ClientError::Io(_)),
        "{err}"
    );
}

#[test]
fn a_controller_that_never_answers_is_a_timeout() {
    let (port, server) = serve(|c| {
        let _ = c.expect();
        std::thread::sleep(Duration::from_millis(800));
    });
    let err = connect(port).err().expect("no answer, no session");
    assert!(matches!(err, ClientError::Timeout(_)), "{err}");
    server.join().unwrap();
}
