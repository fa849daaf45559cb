//! How evenly RTDE packages reach the client on loopback from the emulated controller's RTDE
//! side: the intervals between arrivals at the client, at 125 Hz (CB3) and 500 Hz (e-Series),
//! against the controller's period. Host timing, so run it on a quiet machine.
//!
//!     cargo run --release -p aurl-real --example rtde_jitter -- [PACKAGES]

use aurl_real::rtde::{FieldTable, Received, RtdeClient, ServerConfig, StateSource, Value, serve};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

struct Clock;

impl StateSource for Clock {
    fn output(&mut self, name: &str, t: f64) -> Value {
        match name {
            "timestamp" => Value::Double(t),
            _ => Value::Vector6d([t; 6]),
        }
    }

    fn input(&mut self, _: &str, _: Value) {}
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let packages: usize = std::env::args()
        .nth(1)
        .map_or(2000, |a| a.parse().expect("PACKAGES"));
    println!("rate Hz  period ms  interval p50 ms  p99 ms  max ms  |interval - period| p99 ms");
    for rate in [125.0, 500.0] {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let server = std::thread::spawn(move || {
            let (stream, _) = listener.accept().unwrap();
            let config = ServerConfig {
                controller_version: if rate > 200.0 {
                    (5, 11, 1, 0)
                } else {
                    (3, 15, 7, 0)
                },
                versions: vec![2, 1],
                rate_hz: rate,
                fields: FieldTable::cb3(),
                epoch: None,
            };
            serve(stream, &config, &Arc::new(Mutex::new(Clock))).unwrap();
        });
        let mut client = RtdeClient::connect(("127.0.0.1", port), Duration::from_secs(2)).unwrap();
        client
            .setup_outputs(&["timestamp", "actual_q", "actual_qd"], rate)
            .unwrap();
        client.start().unwrap();
        let mut arrivals = Vec::with_capacity(packages);
        while arrivals.len() < packages {
            if let Received::Data(_) = client.receive().unwrap() {
                arrivals.push(Instant::now());
            }
        }
        client.pause().unwrap();
        drop(client);
        server.join().unwrap();
        let period = 1000.0 / rate;
        let mut intervals: Vec<f64> = arrivals
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64() * 1000.0)
            .collect();
        let mut deviations: Vec<f64> = intervals.iter().map(|i| (i - period).abs()).collect();
        intervals.sort_by(f64::total_cmp);
        deviations.sort_by(f64::total_cmp);
        println!(
            "{rate:7.0}  {period:9.3}  {:15.3}  {:6.3}  {:6.3}  {:.3}",
            percentile(&intervals, 0.5),
            percentile(&intervals, 0.99),
            intervals[intervals.len() - 1],
            percentile(&deviations, 0.99)
        );
    }
}
