//! The cross-entropy method over the unit box, the one derivative-free minimiser both the
//! search (an action whose simulated sound matches a recording) and the calibration (sound
//! parameters whose sound matches a robot's) use: a simulated sound is not differentiable in
//! what it is searched over, and its evaluations are few and costly.
//!
//! Each generation draws `population` points from independent normals (per dimension, the
//! mean and spread given at first), evaluates each, and keeps the best `elites`, whose mean
//! and spread become the next generation's; the spread never falls below `min_spread`, so a
//! dimension that rounds (an integer action) can still move. The evaluation says which point
//! it really ran (clamped into the box, rounded), and the update uses that one. Seeded: the
//! draws are a function of the generator the caller passes and of the values seen, so a run
//! replayed with the same values draws the same points.

use rand::Rng;
use rand_distr::{Distribution, Normal};

/// The method's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Cem {
    /// Evaluations in all.
    pub budget: usize,
    /// Candidates per generation (the last may be smaller, to end on the budget).
    pub population: usize,
    /// Candidates kept to fit the next generation.
    pub elites: usize,
    pub initial_mean: Vec<f64>,
    pub initial_spread: Vec<f64>,
    pub min_spread: f64,
}

/// The best point seen and every evaluation's value, in the order run.
#[derive(Clone, Debug, PartialEq)]
pub struct Minimum {
    pub point: Vec<f64>,
    pub value: f64,
    pub values: Vec<f64>,
}

impl Cem {
    /// Minimises `evaluate(point, index)`, which returns the value and the point it ran.
    /// Panics on settings no caller passes (checked where they are parsed): no budget, a
    /// generation without elites.
    pub fn minimise<R: Rng, E>(
        &self,
        rng: &mut R,
        mut evaluate: impl FnMut(&[f64], usize) -> Result<(f64, Vec<f64>), E>,
    ) -> Result<Minimum, E> {
        assert!(
            self.budget > 0 && self.population > 0 && (1..=self.population).contains(&self.elites)
        );
        let dim = self.initial_mean.len();
        let (mut mean, mut spread) = (self.initial_mean.clone(), self.initial_spread.clone());
        let mut best: Option<(f64, Vec<f64>)> = None;
        let mut values = Vec::with_capacity(self.budget);
        while values.len() < self.budget {
            let size = self.population.min(self.budget - values.len());
            let mut generation = Vec::with_capacity(size);
            for _ in 0..size {
                let drawn: Vec<f64> = (0..dim)
                    .map(|i| {
                        let normal = Normal::new(mean[i], spread[i]).expect("a finite spread");
                        normal.sample(rng)
                    })
                    .collect();
                let (value, ran) = evaluate(&drawn, values.len())?;
                values.push(value);
                if best.as_ref().is_none_or(|(b, _)| value < *b) {
                    best = Some((value, ran.clone()));
                }
                generation.push((value, ran));
            }
            generation.sort_by(|a, b| a.0.total_cmp(&b.0));
            let elites = &generation[..self.elites.min(generation.len())];
            for i in 0..dim {
                let m = elites.iter().map(|(_, u)| u[i]).sum::<f64>() / elites.len() as f64;
                let v = elites.iter().map(|(_, u)| (u[i] - m).powi(2)).sum::<f64>()
                    / elites.len() as f64;
                mean[i] = m;
                spread[i] = v.sqrt().max(self.min_spread);
            }
        }
        let (value, point) = best.expect("a budget of at least one evaluation");
        Ok(Minimum {
            point,
            value,
            values,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn method(budget: usize) -> Cem {
        Cem {
            budget,
            population: 16,
            elites: 4,
            initial_mean: vec![0.5, 0.5],
            initial_spread: vec![0.3, 0.3],
            min_spread: 0.001,
        }
    }

    fn bowl(u: &[f64]) -> f64 {
        (u[0] - 0.2).powi(2) + 4.0 * (u[1] - 0.7).powi(2)
    }

    #[test]
    fn it_finds_a_bowls_bottom_and_a_replay_draws_the_same() {
        let run = |budget| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
            let mut drawn = Vec::new();
            let m = method(budget)
                .minimise(&mut rng, |u, _| {
                    drawn.push(u.to_vec());
                    Ok::<_, ()>((bowl(u), u.to_vec()))
                })
                .unwrap();
            (m, drawn)
        };
        let (m, drawn) = run(320);
        assert!(
            (m.point[0] - 0.2).abs() < 0.01 && (m.point[1] - 0.7).abs() < 0.01,
            "{m:?}"
        );
        assert_eq!(m.values.len(), 320);
        assert_eq!(run(320).1, drawn);
        // A shorter run is the longer one's beginning.
        assert_eq!(run(100).1[..], drawn[..100]);
    }

    #[test]
    fn the_update_uses_the_point_that_ran_and_an_error_stops_it() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        // Every evaluation runs the box's nearest point: the search stays inside it.
        let m = method(200)
            .minimise(&mut rng, |u, _| {
                let ran: Vec<f64> = u.iter().map(|v| v.clamp(0.0, 1.0)).collect();
                Ok::<_, ()>((-(ran[0] + ran[1]), ran))
            })
            .unwrap();
        assert!(m.point.iter().all(|v| (0.99..=1.0).contains(v)), "{m:?}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let e = method(200).minimise(&mut rng, |_, i| {
            if i == 5 {
                Err(i)
            } else {
                Ok((0.0, vec![0.0, 0.0]))
            }
        });
        assert_eq!(e, Err(5));
    }
}
