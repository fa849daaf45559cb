//! `aurl demo`: the whole pipeline on its embedded defaults. While the pipeline is being built it
//! simulates every task on a few random actions and reports what happened and how loud the
//! microphones recorded it.

use super::sim::simulate;
use anyhow::Result;
use aurl_gym::TaskId;
use aurl_sim::{SimBackend, SimConfig};
use clap::Args;
use rand::SeedableRng;

#[derive(Args)]
pub struct DemoArgs {
    /// Episodes per task.
    #[arg(long, default_value_t = 3)]
    episodes: usize,
    /// Seed of the action draws and episodes.
    #[arg(long, default_value_t = 42)]
    seed: u64,
}

pub fn run(args: DemoArgs) -> Result<()> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let mut backend = SimBackend::new(SimConfig::default());
    for task in TaskId::ALL {
        let spec = task.spec();
        println!("== {} ({})", spec.name, spec.title);
        for k in 0..args.episodes {
            let action = spec.sample_action(&mut rng);
            let (_, report) = simulate(&mut backend, &spec, &action, args.seed + k as u64)?;
            let c = &report.contacts;
            let first = c
                .first_strike
                .map_or("none".to_string(), |t| format!("{t:.3} s"));
            let at = c.strike_centroid.map_or(String::new(), |p| {
                format!(" around ({:.2}, {:.2}, {:.2}) m", p[0], p[1], p[2])
            });
            let levels = report
                .audio
                .iter()
                .map(|a| format!("{:.0}", a.peak_dbfs))
                .collect::<Vec<_>>()
                .join("/");
            println!(
                "  {:<44} {:>4} strikes, {:.4} N s, first {first}{at}, peak {levels} dBFS  [{:.0} ms]",
                format!("{:.3?}", report.action),
                c.strikes,
                c.strike_impulse,
                report.wall_ms
            );
        }
    }
    Ok(())
}
