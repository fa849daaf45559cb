//! Boxes of actions: per-dimension bounds, some dimensions integer.

use rand::{Rng, RngExt};
use serde::Serialize;
use thiserror::Error;

/// A box `[low, high]` per dimension; integer dimensions take whole values, inclusive at both
/// ends.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Space {
    pub names: Vec<String>,
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    pub integer: Vec<bool>,
}

/// What is wrong with an action, naming the dimension.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SpaceError {
    #[error("action has {got} values, the space has {expected} ({names})")]
    Length {
        expected: usize,
        got: usize,
        names: String,
    },
    #[error("action value '{name}' is {value}, not a finite number")]
    NotFinite { name: String, value: f64 },
    #[error("action value '{name}' = {value} is outside [{low}, {high}]")]
    OutOfRange {
        name: String,
        value: f64,
        low: f64,
        high: f64,
    },
    #[error("action value '{name}' = {value} must be a whole number")]
    NotInteger { name: String, value: f64 },
    #[error("invalid space: {0}")]
    Invalid(String),
}

impl Space {
    /// A space from its dimensions `(name, low, high, integer)`.
    pub fn new(dims: &[(&str, f64, f64, bool)]) -> Result<Self, SpaceError> {
        for (name, low, high, integer) in dims {
            if !(low.is_finite() && high.is_finite() && low <= high) {
                return Err(SpaceError::Invalid(format!(
                    "'{name}': bounds [{low}, {high}]"
                )));
            }
            if *integer && (low.fract() != 0.0 || high.fract() != 0.0) {
                return Err(SpaceError::Invalid(format!(
                    "'{name}': integer bounds [{low}, {high}]"
                )));
            }
        }
        Ok(Self {
            names: dims.iter().map(|d| d.0.to_string()).collect(),
            low: dims.iter().map(|d| d.1).collect(),
            high: dims.iter().map(|d| d.2).collect(),
            integer: dims.iter().map(|d| d.3).collect(),
        })
    }

    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// A uniform draw: continuous dimensions from `[low, high)`, integer ones from
    /// `{low, ..., high}`.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        (0..self.dim()).map(|i| self.sample_dim(i, rng)).collect()
    }

    /// A uniform draw of dimension `i` alone.
    pub fn sample_dim<R: Rng + ?Sized>(&self, i: usize, rng: &mut R) -> f64 {
        Self::sample_range(self.low[i], self.high[i], self.integer[i], rng)
    }

    /// A uniform draw from `[low, high)` (continuous) or `{low, ..., high}` (integer).
    pub fn sample_range<R: Rng + ?Sized>(low: f64, high: f64, integer: bool, rng: &mut R) -> f64 {
        if integer {
            rng.random_range(low as i64..=high as i64) as f64
        } else if low == high {
            low
        } else {
            rng.random_range(low..high)
        }
    }

    /// Checks an action, naming the first dimension that is wrong.
    pub fn check(&self, x: &[f64]) -> Result<(), SpaceError> {
        if x.len() != self.dim() {
            return Err(SpaceError::Length {
                expected: self.dim(),
                got: x.len(),
                names: self.names.join(", "),
            });
        }
        for (i, &v) in x.iter().enumerate() {
            let name = self.names[i].clone();
            if !v.is_finite() {
                return Err(SpaceError::NotFinite { name, value: v });
            }
            if v < self.low[i] || v > self.high[i] {
                return Err(SpaceError::OutOfRange {
                    name,
                    value: v,
                    low: self.low[i],
                    high: self.high[i],
                });
            }
            if self.integer[i] && v.fract() != 0.0 {
                return Err(SpaceError::NotInteger { name, value: v });
            }
        }
        Ok(())
    }

    pub fn contains(&self, x: &[f64]) -> bool {
        self.check(x).is_ok()
    }

    /// Clamps each value into its bounds (NaN goes to the lower bound).
    pub fn clip(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| {
                if v.is_nan() {
                    self.low[i]
                } else {
                    v.clamp(self.low[i], self.high[i])
                }
            })
            .collect()
    }

    /// Rounds integer dimensions half-up (2.5 -> 3, -2.5 -> -2), as the reference code rounds
    /// predicted counts; continuous dimensions are unchanged.
    pub fn round(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| {
                if self.integer[i] {
                    (v + 0.5).floor()
                } else {
                    v
                }
            })
            .collect()
    }

    /// A predicted action made executable: clamped to the bounds, integers rounded half-up.
    pub fn project(&self, x: &[f64]) -> Vec<f64> {
        self.clip(&self.round(&self.clip(x)))
    }

    /// The middle of the box, integer dimensions rounded half-up: a representative action.
    pub fn center(&self) -> Vec<f64> {
        let mid: Vec<f64> = self
            .low
            .iter()
            .zip(&self.high)
            .map(|(l, h)| 0.5 * (l + h))
            .collect();
        self.round(&mid)
    }

    /// Per-dimension min-max normalisation to [0, 1] with this space's bounds.
    pub fn normalise(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| {
                let span = self.high[i] - self.low[i];
                if span == 0.0 {
                    0.0
                } else {
                    (v - self.low[i]) / span
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn space() -> Space {
        Space::new(&[("v", 0.4, 1.1, false), ("n", 2.0, 5.0, true)]).unwrap()
    }

    #[test]
    fn samples_stay_inside_and_reach_integer_ends() {
        let s = space();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = [false; 4];
        for _ in 0..2000 {
            let x = s.sample(&mut rng);
            assert!(s.contains(&x), "{x:?}");
            seen[(x[1] - 2.0) as usize] = true;
        }
        assert_eq!(
            seen, [true; 4],
            "every integer of [2, 5] is drawn, both ends included"
        );
    }

    #[test]
    fn check_names_the_bad_dimension() {
        let s = space();
        assert!(matches!(
            s.check(&[0.5]),
            Err(SpaceError::Length {
                expected: 2,
                got: 1,
                ..
            })
        ));
        let e = s.check(&[f64::NAN, 3.0]).unwrap_err();
        assert!(e.to_string().contains("'v'"), "{e}");
        assert!(matches!(
            s.check(&[0.5, 6.0]),
            Err(SpaceError::OutOfRange { .. })
        ));
        assert!(matches!(
            s.check(&[0.5, 3.5]),
            Err(SpaceError::NotInteger { .. })
        ));
        assert!(s.check(&[1.1, 5.0]).is_ok(), "bounds are inclusive");
    }

    #[test]
    fn project_rounds_half_up_and_clamps() {
        let s = space();
        assert_eq!(s.project(&[2.0, 2.5]), vec![1.1, 3.0]);
        assert_eq!(s.project(&[0.0, 2.49]), vec![0.4, 2.0]);
        assert_eq!(s.project(&[f64::NAN, 9.7]), vec![0.4, 5.0]);
        assert_eq!(s.round(&[0.7, -2.5]), vec![0.7, -2.0]);
    }

    #[test]
    fn normalise_maps_the_bounds_to_zero_and_one() {
        let s = space();
        assert_eq!(s.normalise(&[0.4, 5.0]), vec![0.0, 1.0]);
        let mid = s.normalise(&[0.75, 3.5]);
        assert!((mid[0] - 0.5).abs() < 1e-12 && (mid[1] - 0.5).abs() < 1e-12);
        let flat = Space::new(&[("c", 2.0, 2.0, false)]).unwrap();
        assert_eq!(
            flat.normalise(&[2.0]),
            vec![0.0],
            "a zero-width dimension maps to 0"
        );
    }

    #[test]
    fn invalid_spaces_are_rejected() {
        assert!(Space::new(&[("x", 1.0, 0.0, false)]).is_err());
        assert!(Space::new(&[("n", 0.5, 3.0, true)]).is_err());
    }
}
