//! How evenly the emulated controller's RTDE packages reach a reader on loopback: the intervals
//! between arrivals of the real backend's recipe (its eight outputs), from the emulator `aurl
//! twin` runs (here with the controller model as its plant: the RTDE side is the same), as a
//! CB3 (125 Hz) and as an e-Series (500 Hz). Host timing, so run it on a quiet machine.
//!
//!     cargo run --release -p aurl-real --example rtde_jitter -- [PACKAGES]

use aurl_gym::TaskId;
use aurl_gym::robot::UR10_CB3;
use aurl_real::backend::OUTPUTS;
use aurl_real::emulator::{Emulator, EmulatorConfig, ModelPlant};
use aurl_real::rtde::{Received, RtdeClient};
use std::time::{Duration, Instant};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let packages: usize = std::env::args()
        .nth(1)
        .map_or(2000, |a| a.parse().expect("PACKAGES"));
    let home = TaskId::Rattling.spec().home;
    println!("controller  rate Hz  interval p50 ms  p99 ms  max ms  |interval - period| p99 ms");
    for (name, config) in [
        ("CB3", EmulatorConfig::cb3(home)),
        ("e-Series", EmulatorConfig::e_series(home)),
    ] {
        let rate = config.rate_hz;
        let twin = Emulator::start(config, || {
            Ok(ModelPlant {
                limits: UR10_CB3,
                sample_rate: 44_100,
                channels: vec!["mic".into()],
            })
        })
        .unwrap();
        let mut client =
            RtdeClient::connect(twin.address(twin.ports().rtde), Duration::from_secs(2)).unwrap();
        client.setup_outputs(&OUTPUTS, rate).unwrap();
        client.start().unwrap();
        let mut arrivals = Vec::with_capacity(packages);
        while arrivals.len() < packages {
            if let Received::Data(_) = client.receive().unwrap() {
                arrivals.push(Instant::now());
            }
        }
        let period = 1000.0 / rate;
        let mut intervals: Vec<f64> = arrivals
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64() * 1000.0)
            .collect();
        let mut deviations: Vec<f64> = intervals.iter().map(|i| (i - period).abs()).collect();
        intervals.sort_by(f64::total_cmp);
        deviations.sort_by(f64::total_cmp);
        println!(
            "{name:10}  {rate:7.0}  {:15.3}  {:6.3}  {:6.3}  {:.3}",
            percentile(&intervals, 0.5),
            percentile(&intervals, 0.99),
            intervals[intervals.len() - 1],
            percentile(&deviations, 0.99)
        );
    }
}
