//! What a protocol costs before it runs (`aurl reproduce --plan`): per kind of stage, how many
//! stages, how many episodes they simulate and how many clips their training passes over
//! (a clip seen once in one epoch is one; BYOL's two views of it count once, and BYOL's epochs
//! leave out the last partial batch, as its runs do). The protocol's
//! run counts its stages from here too, so the plan and the run cannot disagree.

use super::{Protocol, Row};
use aurl_learn::train::views::Variant;

/// One kind of stage of a protocol.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Work {
    pub kind: String,
    pub stages: usize,
    /// Simulated (or, on a robot, executed) episodes.
    pub episodes: usize,
    /// Clips through the network in training, summed over epochs.
    pub training_clips: usize,
}

/// `factors` multiplied, at most `usize::MAX`: a checked protocol's counts are bounded, but
/// their products over many seeds or scaling sizes need not fit a word, and a plan is a
/// report, never a reason to panic.
fn product(factors: &[usize]) -> usize {
    factors.iter().fold(1, |p, &f| p.saturating_mul(f))
}

impl Protocol {
    /// The clips one pretraining run of `variant` pools (a checked protocol's): the variants
    /// that pair recordings of an action see the train split only; `all` pools every task's
    /// clips.
    pub(super) fn pretrain_clips(&self, variant: Variant) -> usize {
        let clips = self.actions * self.repeats;
        match variant {
            Variant::All => self.tasks.len() * clips,
            v if v.pairs_recordings() => (self.actions - self.test_actions) * self.repeats,
            _ => clips,
        }
    }

    /// The stages of a run of this (checked) protocol, by kind, in the order they run.
    pub fn workload(&self) -> Vec<Work> {
        let tasks = self.tasks.len();
        let seeds = self.seeds.len();
        let clips = self.actions * self.repeats;
        let test_clips = self.test_episodes();
        let train_clips = clips - test_clips;
        let work = |kind: String, stages, episodes, training_clips| Work {
            kind,
            stages,
            episodes,
            training_clips,
        };
        // Filming costs a collection about as much again (BENCHMARKS.md), at a rate not yet
        // measured: a kind of its own, so that no projection takes the unfilmed rate for it.
        let collect = if self.video_weights.is_some() {
            "collect, film and split"
        } else {
            "collect and split"
        };
        let mut out = vec![work(collect.into(), tasks, tasks * clips, 0)];
        for (method, v) in self.pretrainings() {
            // `all` runs once per seed over every task.
            let stages = match v {
                Variant::All => seeds,
                _ => tasks * seeds,
            };
            let per_run = self.pretrain_clips(v);
            let per_epoch = per_run / self.pretrain_batch * self.pretrain_batch;
            out.push(work(
                format!("pretrain {}", super::pretraining_name(method, v)),
                stages,
                0,
                product(&[stages, per_epoch, self.pretrain_epochs]),
            ));
        }
        let scaled_clips = self
            .scaling_sizes
            .iter()
            .fold(0usize, |t, n| t.saturating_add(n * self.repeats));
        for row in self.rows() {
            let epochs = match row {
                Row::Random | Row::Oracle => 0,
                Row::Aurl(_) | Row::Beyond(_) | Row::PreAudio | Row::PreVideo => self.probe_epochs,
                Row::Sup | Row::SupAug => self.supervised_epochs,
            };
            let scaled = row.scaled();
            let runs = 1 + if scaled { self.scaling_sizes.len() } else { 0 };
            let stages = product(&[tasks, seeds, runs]);
            let per_seed = train_clips.saturating_add(if scaled { scaled_clips } else { 0 });
            out.push(work(
                format!("evaluate {}", row.label()),
                stages,
                0,
                product(&[tasks, seeds, per_seed, epochs]),
            ));
        }
        let budget = self.search.budget;
        out.push(work(
            "search".into(),
            tasks,
            product(&[tasks, test_clips, budget]),
            0,
        ));
        let rolled = self.rolled_out_methods();
        out.push(work(
            "rollouts".into(),
            tasks * seeds,
            product(&[tasks, seeds, rolled, test_clips]),
            0,
        ));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::Scale;

    #[test]
    fn the_papers_workload_is_its_arithmetic() {
        let p = Protocol::of(Scale::Paper).checked().unwrap();
        let w = p.workload();
        let get = |kind: &str| w.iter().find(|k| k.kind == kind).unwrap().clone();
        // 5 tasks x 1 000 actions x 5 repeats.
        assert_eq!(get("collect and split").episodes, 25_000);
        // AuRL: 5 tasks x 3 seeds, each 1 000 epochs of the 4 whole batches of 1 024 in
        // 5 000 clips; AuRL+Act of the 3 in the 4 000 train clips; AuRL+All: 3 runs of the 24
        // in 25 000 clips.
        assert_eq!(get("pretrain aurl").training_clips, 15 * 4_096 * 1_000);
        assert_eq!(get("pretrain act").training_clips, 15 * 3_072 * 1_000);
        assert_eq!(get("pretrain all").training_clips, 3 * 24_576 * 1_000);
        // 200 test actions x 5 repeats x 64 episodes, per task.
        assert_eq!(get("search").episodes, 5 * 1_000 * 64);
        // Random, Oracle, Sup, Sup+Aug, AuRL, AuRL+AA, the search and the truth.
        assert_eq!(get("rollouts").episodes, 5 * 3 * 8 * 1_000);
        // Sup at every scaling size too: 5 tasks x 3 seeds x 6 points.
        assert_eq!(get("evaluate Sup").stages, 5 * 3 * 6);
        assert_eq!(get("evaluate Oracle").training_clips, 0);
    }
}
