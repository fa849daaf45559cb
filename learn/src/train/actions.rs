//! Actions as the probe and the paper's Table 1 see them: min-max normalised per dimension with
//! the train split's statistics (so that every dimension weighs alike in the error), the mean
//! squared error of the paper (squared error summed over the dimensions, averaged over the test
//! samples, in normalised units), and a prediction made executable again (back in task units,
//! clamped into the task's space, integer dimensions rounded half-up, by `Space::project`).

use aurl_gym::Space;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum ActionError {
    #[error("no train actions to take statistics from")]
    Empty,
    #[error("action {index} has {found} dimensions, the others {expected}")]
    Dimensions {
        index: usize,
        found: usize,
        expected: usize,
    },
    #[error("action {index}, dimension {dim}, is {value}: actions are finite numbers")]
    NotFinite {
        index: usize,
        dim: usize,
        value: f64,
    },
    #[error("{truth} true actions against {predicted} predictions")]
    Count { truth: usize, predicted: usize },
}

fn check(actions: &[Vec<f64>], expected: usize) -> Result<(), ActionError> {
    for (index, a) in actions.iter().enumerate() {
        if a.len() != expected {
            return Err(ActionError::Dimensions {
                index,
                found: a.len(),
                expected,
            });
        }
        if let Some((dim, &value)) = a.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ActionError::NotFinite { index, dim, value });
        }
    }
    Ok(())
}

/// The train split's per-dimension minimum and maximum.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActionScaler {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

impl ActionScaler {
    pub fn fit(train: &[Vec<f64>]) -> Result<Self, ActionError> {
        let first = train.first().ok_or(ActionError::Empty)?;
        check(train, first.len())?;
        let mut min = first.clone();
        let mut max = first.clone();
        for a in train {
            for (d, &v) in a.iter().enumerate() {
                min[d] = min[d].min(v);
                max[d] = max[d].max(v);
            }
        }
        Ok(ActionScaler { min, max })
    }

    pub fn dim(&self) -> usize {
        self.min.len()
    }

    /// To [0, 1] over the train range (0 on a dimension the train split never varies).
    pub fn normalise(&self, action: &[f64]) -> Vec<f64> {
        action
            .iter()
            .enumerate()
            .map(|(d, &v)| {
                let span = self.max[d] - self.min[d];
                if span > 0.0 {
                    (v - self.min[d]) / span
                } else {
                    0.0
                }
            })
            .collect()
    }

    pub fn denormalise(&self, normalised: &[f64]) -> Vec<f64> {
        normalised
            .iter()
            .enumerate()
            .map(|(d, &v)| self.min[d] + v * (self.max[d] - self.min[d]))
            .collect()
    }

    /// A normalised prediction as the robot would execute it: in task units, inside `space`,
    /// integer dimensions rounded half-up.
    pub fn executable(&self, space: &Space, normalised: &[f64]) -> Vec<f64> {
        space.project(&self.denormalise(normalised))
    }
}

/// the paper's error: per sample the squared error summed over the dimensions, then the mean over
/// samples; both in the same (normalised) units.
pub fn mse(truth: &[Vec<f64>], predicted: &[Vec<f64>]) -> Result<f64, ActionError> {
    if truth.len() != predicted.len() {
        return Err(ActionError::Count {
            truth: truth.len(),
            predicted: predicted.len(),
        });
    }
    let dim = truth.first().ok_or(ActionError::Empty)?.len();
    check(truth, dim)?;
    check(predicted, dim)?;
    let total: f64 = truth
        .iter()
        .zip(predicted)
        .map(|(t, p)| t.iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum::<f64>())
        .sum();
    Ok(total / truth.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_uses_the_train_range_and_inverts() {
        let s = ActionScaler::fit(&[vec![1.0, 5.0, 2.0], vec![3.0, 5.0, 4.0]]).unwrap();
        assert_eq!(s.normalise(&[2.0, 5.0, 5.0]), vec![0.5, 0.0, 1.5]);
        assert_eq!(s.denormalise(&[0.5, 0.0, 1.5]), vec![2.0, 5.0, 5.0]);
        assert_eq!(ActionScaler::fit(&[]).unwrap_err(), ActionError::Empty);
        assert!(matches!(
            ActionScaler::fit(&[vec![1.0], vec![1.0, 2.0]]),
            Err(ActionError::Dimensions { index: 1, .. })
        ));
        assert!(matches!(
            ActionScaler::fit(&[vec![f64::NAN]]),
            Err(ActionError::NotFinite { .. })
        ));
    }

    /// Summed over dimensions, averaged over samples: (0.25 + 1) and (0 + 0.04), over 2.
    #[test]
    fn the_error_is_summed_over_dimensions_and_averaged_over_samples() {
        let truth = [vec![0.5, 1.0], vec![0.2, 0.2]];
        let predicted = [vec![0.0, 0.0], vec![0.2, 0.4]];
        let e = mse(&truth, &predicted).unwrap();
        assert!((e - (1.25 + 0.04) / 2.0).abs() < 1e-12, "{e}");
        assert!(matches!(
            mse(&truth, &predicted[..1]),
            Err(ActionError::Count { .. })
        ));
    }

    #[test]
    fn a_prediction_is_made_executable_in_task_units() {
        let space = Space::new(&[("v", 0.4, 1.1, false), ("n", 2.0, 5.0, true)]).unwrap();
        let s = ActionScaler::fit(&[vec![0.4, 2.0], vec![1.0, 5.0]]).unwrap();
        // 1.5 of the train range is past the space's bound; 0.5 of 2 ... 5 is 3.5, rounded up.
        assert_eq!(s.executable(&space, &[1.5, 0.5]), vec![1.1, 4.0]);
        assert_eq!(s.executable(&space, &[-1.0, 0.4]), vec![0.4, 3.0]);
    }
}
