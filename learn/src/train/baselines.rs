//! The paper's two reference points, which learn nothing from sound: Random, a train action
//! drawn at random for each test sample (seeded), and Oracle, the train action nearest (L2, in
//! normalised units) to each test sample's true action, the best any method that can only
//! choose among the train actions could do.

use super::actions::ActionScaler;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// For each of `tests` samples, a train action drawn uniformly (with replacement).
pub fn random(train: &[Vec<f64>], tests: usize, seed: u64) -> Vec<Vec<f64>> {
    if train.is_empty() {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..tests)
        .map(|_| train[rng.random_range(0..train.len())].clone())
        .collect()
}

/// For each test action, the nearest train action in normalised units (the first of equals).
pub fn oracle(train: &[Vec<f64>], test: &[Vec<f64>], scaler: &ActionScaler) -> Vec<Vec<f64>> {
    let normal: Vec<Vec<f64>> = train.iter().map(|a| scaler.normalise(a)).collect();
    test.iter()
        .map(|t| {
            let t = scaler.normalise(t);
            let best = normal
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let d: f64 = a.iter().zip(&t).map(|(x, y)| (x - y).powi(2)).sum();
                    (i, d)
                })
                .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
            train[best.0].clone()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::actions::mse;

    fn actions(n: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| vec![rng.random_range(0.0..1.0), rng.random_range(2.0..8.0)])
            .collect()
    }

    #[test]
    fn oracle_picks_the_nearest_and_beats_random() {
        let train = actions(800, 1);
        let test = actions(200, 2);
        let scaler = ActionScaler::fit(&train).unwrap();
        let norm = |v: &[Vec<f64>]| v.iter().map(|a| scaler.normalise(a)).collect::<Vec<_>>();
        let o = oracle(&train, &test, &scaler);
        let r = random(&train, test.len(), 3);
        let (eo, er) = (
            mse(&norm(&test), &norm(&o)).unwrap(),
            mse(&norm(&test), &norm(&r)).unwrap(),
        );
        println!("MSE: oracle {eo:.4}, random {er:.4}");
        assert!(eo < 0.1 * er, "{eo} against {er}");
        // A test action among the train actions is its own nearest.
        assert_eq!(
            oracle(&train, &train[5..6], &scaler),
            vec![train[5].clone()]
        );
        assert!(r.iter().all(|a| train.contains(a)));
        assert_eq!(random(&train, 10, 3), random(&train, 10, 3));
        assert_ne!(random(&train, 10, 3), random(&train, 10, 4));
    }
}
