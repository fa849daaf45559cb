//! Which action of one dataset is which of the other's: by value, since two collections (a
//! simulator's and a robot's, say) number their actions independently. An action is paired
//! with the other side's equal action where there is one, else with its nearest in the task's
//! normalised action space (every dimension scaled to [0, 1] by its bounds), and the distance
//! is kept, so that a reader sees how far apart "the same action" was.

use aurl_gym::Space;

/// Values closer than this in the normalised space are the same action (a recorded action
/// read back through text loses its last bits).
pub const EXACT: f64 = 1e-9;

/// One action of side A and its counterpart on side B.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActionPair {
    pub action_a: usize,
    pub action_b: usize,
    /// Euclidean distance in the normalised action space (0 for an exact match).
    pub distance: f64,
    pub exact: bool,
}

/// Pairs every action of `a` (id, value) with its nearest of `b`; the first of several equally
/// near. Empty when either side has none.
pub fn pair_actions(
    space: &Space,
    a: &[(usize, Vec<f64>)],
    b: &[(usize, Vec<f64>)],
) -> Vec<ActionPair> {
    let normal_b: Vec<(usize, Vec<f64>)> = b
        .iter()
        .map(|(id, value)| (*id, space.normalise(value)))
        .collect();
    a.iter()
        .filter_map(|(id_a, value)| {
            let x = space.normalise(value);
            normal_b
                .iter()
                .map(|(id_b, y)| {
                    let d = x
                        .iter()
                        .zip(y)
                        .map(|(p, q)| (p - q).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    (*id_b, d)
                })
                .min_by(|p, q| p.1.total_cmp(&q.1))
                .map(|(action_b, distance)| ActionPair {
                    action_a: *id_a,
                    action_b,
                    distance,
                    exact: distance <= EXACT,
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> Space {
        Space::new(&[("speed", 0.0, 2.0, false), ("swings", 1.0, 5.0, true)]).unwrap()
    }

    #[test]
    fn equal_actions_pair_exactly_and_others_with_their_nearest() {
        let a = vec![
            (0, vec![1.0, 3.0]),
            (1, vec![0.2, 1.0]),
            (2, vec![1.9, 5.0]),
        ];
        let b = vec![
            (7, vec![0.0, 1.0]),
            (8, vec![1.0, 3.0]),
            (9, vec![2.0, 4.0]),
        ];
        let pairs = pair_actions(&space(), &a, &b);
        let expected = [
            (0, 8, 0.0, true),
            // (0.2 - 0) / 2 in speed, same swings.
            (1, 7, 0.1, false),
            // 0.05 in speed, 0.25 in swings.
            (2, 9, (0.05f64.powi(2) + 0.25f64.powi(2)).sqrt(), false),
        ];
        assert_eq!(pairs.len(), expected.len());
        for (p, (ia, ib, d, exact)) in pairs.iter().zip(expected) {
            assert_eq!((p.action_a, p.action_b, p.exact), (ia, ib, exact), "{p:?}");
            assert!((p.distance - d).abs() < 1e-12, "{p:?} against {d}");
        }
    }

    #[test]
    fn nothing_pairs_with_an_empty_side() {
        assert!(pair_actions(&space(), &[(0, vec![1.0, 2.0])], &[]).is_empty());
        assert!(pair_actions(&space(), &[], &[(0, vec![1.0, 2.0])]).is_empty());
    }
}
