//! One episode's physical draws (`aurl_gym::variation`) applied to a copy of MuJoCo's compiled
//! model, as robosuite's and Isaac Lab's randomisers do to theirs: the compiled arrays are
//! edited, then `mj_setConst` recomputes what the compiler derives from them (subtree masses,
//! the inverse weights the solver scales by, the mean inertia), so that the copy is the model
//! MuJoCo would have compiled from edited files, without a compile per episode. The default
//! model is never touched: a reset without a draw swaps it in again, which is what makes a
//! plain episode after a varied one identical to one that never saw a draw.

use aurl_gym::variation::{Draw, Quantity, Target, VaryError};
use mujoco_rs::prelude::*;

/// A copy of `default` with the physical draws among `draws` applied (each matching at least
/// one body, joint or site; a microphone only among `microphones`, the task's sites); the
/// sound ones are the sound model's.
pub(crate) fn varied_model(
    default: &MjModel,
    draws: &[Draw],
    microphones: &[&str],
) -> Result<MjModel, VaryError> {
    let mut model = default.clone();
    for draw in draws {
        if let Target::Physics(quantity) = &draw.target {
            apply(&mut model, draw, quantity, microphones)?;
        }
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

fn apply(
    model: &mut MjModel,
    draw: &Draw,
    physics: &Quantity,
    microphones: &[&str],
) -> Result<(), VaryError> {
    let bodies = || names(model, MjtObjBase::mjOBJ_BODY, model.nbody());
    match physics {
        Quantity::Mass(pattern) => {
            let found = draw.matching(pattern, &bodies(), "body")?;
            if found.iter().all(|&b| model.body_mass()[b] == 0.0) {
                return Err(draw.refused(format!("{pattern:?} matches only massless bodies")));
            }
            for b in found {
                let mass = model.body_mass()[b];
                if mass == 0.0 {
                    continue;
                }
                let varied = draw.applied_to(mass, 0.0, true, "a mass")?;
                model.body_mass_mut()[b] = varied;
                for i in &mut model.body_inertia_mut()[b] {
                    *i *= varied / mass;
                }
            }
        }
        Quantity::Friction(pattern)
        | Quantity::ContactTimeconst(pattern)
        | Quantity::ContactDampratio(pattern) => {
            let found = draw.matching(pattern, &bodies(), "body")?;
            let geoms: Vec<usize> = (0..model.ngeom() as usize)
                .filter(|&g| found.contains(&(model.geom_bodyid()[g] as usize)))
                .collect();
            if geoms.is_empty() {
                return Err(draw.refused(format!("{pattern:?}'s bodies have no geoms")));
            }
            for g in geoms {
                if let Quantity::Friction(_) = physics {
                    let f = model.geom_friction()[g][0];
                    model.geom_friction_mut()[g][0] =
                        draw.applied_to(f, 0.0, false, "a friction")?;
                    continue;
                }
                let k = usize::from(matches!(physics, Quantity::ContactDampratio(_)));
                let solref = model.geom_solref()[g];
                if solref[0] <= 0.0 {
                    return Err(draw.refused(format!(
                        "geom {g} gives its contacts' stiffness and damping directly (solref {solref:?}), not a time constant and a damping ratio"
                    )));
                }
                let what = ["a contact time constant", "a contact damping ratio"][k];
                model.geom_solref_mut()[g][k] = draw.applied_to(solref[k], 0.0, true, what)?;
            }
        }
        Quantity::JointStiffness(pattern) | Quantity::JointDamping(pattern) => {
            let joints = names(model, MjtObjBase::mjOBJ_JOINT, model.njnt());
            for j in draw.matching(pattern, &joints, "joint")? {
                let owner = format!("joint {}", joints[j]);
                if let Quantity::JointStiffness(_) = physics {
                    let k = draw.scalable(model.jnt_stiffness()[j], "stiffness", &owner)?;
                    model.jnt_stiffness_mut()[j] = draw.applied_to(k, 0.0, false, "a stiffness")?;
                    continue;
                }
                let first = model.jnt_dofadr()[j] as usize;
                for dof in first..first + crate::scene::joint_dofs(model.jnt_type()[j]) {
                    let c = draw.scalable(model.dof_damping()[dof], "damping", &owner)?;
                    model.dof_damping_mut()[dof] = draw.applied_to(c, 0.0, false, "a damping")?;
                }
            }
        }
        Quantity::MicrophonePosition { site, axis } => {
            draw.check_microphone(site, microphones)?;
            let sites = names(model, MjtObjBase::mjOBJ_SITE, model.nsite());
            for s in draw.matching(site, &sites, "site")? {
                let p = model.site_pos()[s][*axis];
                model.site_pos_mut()[s][*axis] = draw.spread.apply(p, draw.value);
            }
        }
    }
    Ok(())
}
