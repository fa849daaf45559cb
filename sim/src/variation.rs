//! One episode's physical draws (`aurl_gym::variation`) applied to a copy of MuJoCo's compiled
//! model, as robosuite's and Isaac Lab's randomisers do to theirs: the compiled arrays are
//! edited, then `mj_setConst` recomputes what the compiler derives from them (subtree masses,
//! the inverse weights the solver scales by, the mean inertia), so that the copy is the model
//! MuJoCo would have compiled from edited files, without a compile per episode. The default
//! model is never touched: going back
//! to it is swapping it in again, which is what makes a plain episode after a varied one
//! identical to one that never saw a draw.

use aurl_gym::variation::{Draw, Quantity, Spread, VaryError, matches};
use mujoco_rs::prelude::*;

/// A copy of `default` with the physical draws `draws` applied (each matching at least one
/// body, joint or site; a microphone only among `microphones`, the task's sites).
pub(crate) fn varied_model(
    default: &MjModel,
    draws: &[&Draw],
    microphones: &[&str],
) -> Result<MjModel, VaryError> {
    let mut model = default.clone();
    for draw in draws {
        apply(&mut model, draw, microphones)?;
    }
    let mut data = MjData::new(&mut model);
    data.set_const();
    drop(data);
    Ok(model)
}

fn names(model: &MjModel, kind: MjtObjBase, count: i64) -> Vec<String> {
    (0..count as usize)
        .map(|i| model.id_to_name(kind, i).unwrap_or_default().to_string())
        .collect()
}

/// The indices whose name matches `pattern`, or an error that says what the scene has.
fn matching(
    draw: &Draw,
    pattern: &str,
    names: &[String],
    what: &str,
) -> Result<Vec<usize>, VaryError> {
    let found: Vec<usize> = (0..names.len())
        .filter(|&i| !names[i].is_empty() && matches(pattern, &names[i]))
        .collect();
    if found.is_empty() {
        let mut known: Vec<&str> = names
            .iter()
            .map(String::as_str)
            .filter(|n| !n.is_empty())
            .collect();
        known.truncate(40);
        return Err(parameter(
            draw,
            format!(
                "{pattern:?} matches no {what} of the scene; it has {}",
                known.join(", ")
            ),
        ));
    }
    Ok(found)
}

fn parameter(draw: &Draw, why: String) -> VaryError {
    VaryError::Parameter {
        parameter: draw.name.clone(),
        why,
    }
}

/// `value` drawn for `draw` on `default`, refused below `floor` (or at it, where `strict`).
fn value(draw: &Draw, default: f64, floor: f64, strict: bool, of: &str) -> Result<f64, VaryError> {
    let v = draw.spread.apply(default, draw.value);
    if !v.is_finite() || v < floor || (strict && v == floor) {
        return Err(parameter(
            draw,
            format!(
                "the draw {} takes {of} from {default} to {v}, out of its range",
                draw.value
            ),
        ));
    }
    Ok(v)
}

fn apply(model: &mut MjModel, draw: &Draw, microphones: &[&str]) -> Result<(), VaryError> {
    let aurl_gym::variation::Target::Physics(physics) = &draw.target else {
        return Err(parameter(draw, "is not a physical parameter".into()));
    };
    let bodies = || names(model, MjtObjBase::mjOBJ_BODY, model.nbody());
    // The geoms of the bodies that match.
    let geoms_of = |model: &MjModel, body_ids: &[usize]| -> Vec<usize> {
        (0..model.ngeom() as usize)
            .filter(|&g| body_ids.contains(&(model.geom_bodyid()[g] as usize)))
            .collect()
    };
    match physics {
        Quantity::Mass(pattern) => {
            let found = matching(draw, pattern, &bodies(), "body")?;
            if found.iter().all(|&b| model.body_mass()[b] == 0.0) {
                return Err(parameter(
                    draw,
                    format!("{pattern:?} matches only massless bodies"),
                ));
            }
            for b in found {
                let mass = model.body_mass()[b];
                if mass == 0.0 {
                    continue;
                }
                let varied = value(draw, mass, 0.0, true, "a mass")?;
                model.body_mass_mut()[b] = varied;
                for i in &mut model.body_inertia_mut()[b] {
                    *i *= varied / mass;
                }
            }
        }
        Quantity::Friction(pattern)
        | Quantity::ContactTimeconst(pattern)
        | Quantity::ContactDampratio(pattern) => {
            let found = matching(draw, pattern, &bodies(), "body")?;
            let geoms = geoms_of(model, &found);
            if geoms.is_empty() {
                return Err(parameter(
                    draw,
                    format!("{pattern:?}'s bodies have no geoms"),
                ));
            }
            for g in geoms {
                match physics {
                    Quantity::Friction(_) => {
                        let f = model.geom_friction()[g][0];
                        model.geom_friction_mut()[g][0] = value(draw, f, 0.0, false, "a friction")?;
                    }
                    _ => {
                        let k = usize::from(matches!(physics, Quantity::ContactDampratio(_)));
                        let solref = model.geom_solref()[g];
                        if solref[0] <= 0.0 {
                            return Err(parameter(
                                draw,
                                format!(
                                    "geom {g} gives its contacts' stiffness and damping directly (solref {solref:?}), not a time constant and a damping ratio"
                                ),
                            ));
                        }
                        let what = ["a contact time constant", "a contact damping ratio"][k];
                        model.geom_solref_mut()[g][k] = value(draw, solref[k], 0.0, true, what)?;
                    }
                }
            }
        }
        Quantity::JointStiffness(pattern) | Quantity::JointDamping(pattern) => {
            let joints = names(model, MjtObjBase::mjOBJ_JOINT, model.njnt());
            let found = matching(draw, pattern, &joints, "joint")?;
            // A factor on nothing changes nothing: refused rather than silently ignored.
            let scalable = |v: f64, what: &str, j: usize| {
                if v == 0.0 && matches!(draw.spread, Spread::Scale(_)) {
                    Err(parameter(
                        draw,
                        format!("joint {} has no {what} to scale", joints[j]),
                    ))
                } else {
                    Ok(v)
                }
            };
            for j in found {
                if matches!(physics, Quantity::JointStiffness(_)) {
                    let k = scalable(model.jnt_stiffness()[j], "stiffness", j)?;
                    model.jnt_stiffness_mut()[j] = value(draw, k, 0.0, false, "a stiffness")?;
                } else {
                    let first = model.jnt_dofadr()[j] as usize;
                    for dof in first..first + crate::scene::joint_dofs(model.jnt_type()[j]) {
                        let c = scalable(model.dof_damping()[dof], "damping", j)?;
                        model.dof_damping_mut()[dof] = value(draw, c, 0.0, false, "a damping")?;
                    }
                }
            }
        }
        Quantity::MicrophonePosition { site, axis } => {
            if !microphones.contains(&site.as_str()) {
                return Err(parameter(
                    draw,
                    format!(
                        "{site:?} is not one of the task's microphones ({})",
                        microphones.join(", ")
                    ),
                ));
            }
            let sites = names(model, MjtObjBase::mjOBJ_SITE, model.nsite());
            for s in matching(draw, site, &sites, "site")? {
                let p = model.site_pos()[s][*axis];
                model.site_pos_mut()[s][*axis] = draw.spread.apply(p, draw.value);
            }
        }
    }
    Ok(())
}
