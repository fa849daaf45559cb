//! Nelder and Mead's simplex method in the unit box, for the calibration: a few continuous
//! parameters whose objective, with common random numbers, is deterministic and smooth, and
//! often a long valley (a louder gain trades against a lossier plate), which the simplex
//! follows where a population method's axis-aligned spreads collapse across it. Points are
//! clamped into the box; the standard coefficients (reflection 1, expansion 2, contraction
//! 1/2, shrink 1/2). Deterministic: a run replayed with the same values visits the same
//! points.

/// The best point seen and every evaluation's value, in the order run.
pub use crate::cem::Minimum;

/// Minimises `evaluate(point, index)` within `budget` evaluations, from `start`, with a first
/// simplex `step` along each axis (away from the nearer wall).
pub fn minimise<E>(
    start: &[f64],
    step: f64,
    budget: usize,
    mut evaluate: impl FnMut(&[f64], usize) -> Result<f64, E>,
) -> Result<Minimum, E> {
    let dim = start.len();
    let clamp = |p: Vec<f64>| -> Vec<f64> { p.into_iter().map(|v| v.clamp(0.0, 1.0)).collect() };
    let mut values = Vec::new();
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut eval = |p: &[f64], values: &mut Vec<f64>| -> Result<Option<f64>, E> {
        if values.len() >= budget {
            return Ok(None);
        }
        let v = evaluate(p, values.len())?;
        values.push(v);
        if best.as_ref().is_none_or(|(b, _)| v < *b) {
            best = Some((v, p.to_vec()));
        }
        Ok(Some(v))
    };
    let mut simplex: Vec<(f64, Vec<f64>)> = Vec::with_capacity(dim + 1);
    let first = clamp(start.to_vec());
    let Some(v) = eval(&first, &mut values)? else {
        return Ok(finish(best, values));
    };
    simplex.push((v, first.clone()));
    for i in 0..dim {
        let mut p = first.clone();
        p[i] = if p[i] + step <= 1.0 {
            p[i] + step
        } else {
            p[i] - step
        };
        let Some(v) = eval(&p, &mut values)? else {
            return Ok(finish(best, values));
        };
        simplex.push((v, p));
    }
    let along = |a: &[f64], b: &[f64], t: f64| -> Vec<f64> {
        clamp(a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect())
    };
    loop {
        simplex.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (worst_value, worst) = simplex[dim].clone();
        let centroid: Vec<f64> = (0..dim)
            .map(|i| simplex[..dim].iter().map(|(_, p)| p[i]).sum::<f64>() / dim as f64)
            .collect();
        let reflected = along(&worst, &centroid, 2.0);
        let Some(r) = eval(&reflected, &mut values)? else {
            break;
        };
        if r < simplex[0].0 {
            let expanded = along(&worst, &centroid, 3.0);
            let Some(e) = eval(&expanded, &mut values)? else {
                break;
            };
            simplex[dim] = if e < r { (e, expanded) } else { (r, reflected) };
        } else if r < simplex[dim - 1].0 {
            simplex[dim] = (r, reflected);
        } else {
            // Contract towards the better of the worst and its reflection.
            let (towards, limit) = if r < worst_value {
                (reflected.clone(), r)
            } else {
                (worst.clone(), worst_value)
            };
            let contracted = along(&centroid, &towards, 0.5);
            let Some(c) = eval(&contracted, &mut values)? else {
                break;
            };
            if c < limit {
                simplex[dim] = (c, contracted);
            } else {
                let best_point = simplex[0].1.clone();
                for vertex in simplex.iter_mut().skip(1) {
                    let shrunk = along(&best_point, &vertex.1, 0.5);
                    let Some(s) = eval(&shrunk, &mut values)? else {
                        return Ok(finish(best, values));
                    };
                    *vertex = (s, shrunk);
                }
            }
        }
    }
    Ok(finish(best, values))
}

fn finish(best: Option<(f64, Vec<f64>)>, values: Vec<f64>) -> Minimum {
    let (value, point) = best.expect("a budget of at least one evaluation");
    Minimum {
        point,
        value,
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_follows_a_narrow_valley_to_its_bottom_inside_the_box() {
        // A valley along u0 + u1 = 1.2 whose floor falls to (0.3, 0.9).
        let valley = |u: &[f64]| 100.0 * (u[0] + u[1] - 1.2).powi(2) + (u[0] - 0.3).powi(2);
        let m = minimise(&[0.5, 0.5], 0.1, 200, |u, _| Ok::<_, ()>(valley(u))).unwrap();
        assert!(
            (m.point[0] - 0.3).abs() < 0.01 && (m.point[1] - 0.9).abs() < 0.01,
            "{m:?}"
        );
        assert!(m.values.len() <= 200);
        // A minimum outside the box ends on its wall.
        let m = minimise(&[0.5], 0.2, 60, |u, _| Ok::<_, ()>((u[0] - 1.5).powi(2))).unwrap();
        assert!((m.point[0] - 1.0).abs() < 1e-6, "{m:?}");
    }

    #[test]
    fn a_replay_visits_the_same_points_and_an_error_stops_it() {
        let run = || {
            let mut seen = Vec::new();
            minimise(&[0.2, 0.7, 0.5], 0.1, 50, |u, _| {
                seen.push(u.to_vec());
                Ok::<_, ()>(u.iter().map(|v| (v - 0.4).powi(2)).sum())
            })
            .unwrap();
            seen
        };
        assert_eq!(run(), run());
        let e = minimise(
            &[0.5],
            0.1,
            50,
            |_, i| if i == 3 { Err(i) } else { Ok(1.0) },
        );
        assert_eq!(e, Err(3));
    }
}
