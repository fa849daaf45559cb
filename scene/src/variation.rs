//! One episode's physical draws (`aurl_gym::variation`) applied to a copy of the scene's
//! description, for an engine that builds its world from it (rapier does, at every reset). The
//! names mean what they mean to MuJoCo's compiled model (`aurl_sim`'s own copy of this): a
//! body's mass with its inertia, the sliding friction and `solref` of its geoms, a joint's
//! spring and damping, a site's position in its body's frame.

use crate::Scene;
use aurl_gym::variation::{Draw, Quantity, Target, VaryError};

/// A copy of `scene` with the physical draws of `draws` applied (the others left to the sound
/// model); a microphone only among `microphones`, the task's sites.
pub fn varied(scene: &Scene, draws: &[Draw], microphones: &[&str]) -> Result<Scene, VaryError> {
    let mut varied = scene.clone();
    for draw in draws {
        if let Target::Physics(quantity) = &draw.target {
            apply(&mut varied, draw, quantity, microphones)?;
        }
    }
    Ok(varied)
}

fn apply(
    scene: &mut Scene,
    draw: &Draw,
    quantity: &Quantity,
    microphones: &[&str],
) -> Result<(), VaryError> {
    let bodies: Vec<String> = scene.bodies.iter().map(|b| b.name.clone()).collect();
    match quantity {
        Quantity::Mass(pattern) => {
            let found = draw.matching(pattern, &bodies, "body")?;
            if found.iter().all(|&b| scene.bodies[b].inertial.mass == 0.0) {
                return Err(draw.refused(format!("{pattern:?} matches only massless bodies")));
            }
            for b in found {
                let inertial = &mut scene.bodies[b].inertial;
                if inertial.mass == 0.0 {
                    continue;
                }
                let mass = draw.applied_to(inertial.mass, 0.0, true, "a mass")?;
                inertial.tensor *= mass / inertial.mass;
                inertial.mass = mass;
            }
        }
        Quantity::Friction(pattern)
        | Quantity::ContactTimeconst(pattern)
        | Quantity::ContactDampratio(pattern) => {
            let found = draw.matching(pattern, &bodies, "body")?;
            let mut any = false;
            for geom in scene.geoms.iter_mut().filter(|g| found.contains(&g.body)) {
                any = true;
                let contact = &mut geom.contact;
                match quantity {
                    Quantity::Friction(_) => {
                        contact.friction[0] =
                            draw.applied_to(contact.friction[0], 0.0, false, "a friction")?;
                    }
                    Quantity::ContactTimeconst(_) => {
                        contact.solref[0] = draw.applied_to(
                            contact.solref[0],
                            0.0,
                            true,
                            "a contact time constant",
                        )?;
                    }
                    _ => {
                        contact.solref[1] = draw.applied_to(
                            contact.solref[1],
                            0.0,
                            true,
                            "a contact damping ratio",
                        )?;
                    }
                }
            }
            if !any {
                return Err(draw.refused(format!("{pattern:?}'s bodies have no geoms")));
            }
        }
        Quantity::JointStiffness(pattern) | Quantity::JointDamping(pattern) => {
            let joints: Vec<(usize, usize)> = scene
                .bodies
                .iter()
                .enumerate()
                .flat_map(|(b, body)| (0..body.joints.len()).map(move |j| (b, j)))
                .collect();
            let names: Vec<String> = joints
                .iter()
                .map(|&(b, j)| scene.bodies[b].joints[j].name.clone())
                .collect();
            for i in draw.matching(pattern, &names, "joint")? {
                let (b, j) = joints[i];
                let owner = format!("joint {}", names[i]);
                let joint = &mut scene.bodies[b].joints[j];
                if let Quantity::JointStiffness(_) = quantity {
                    let k = draw.scalable(joint.stiffness, "stiffness", &owner)?;
                    joint.stiffness = draw.applied_to(k, 0.0, false, "a stiffness")?;
                } else {
                    let c = draw.scalable(joint.damping, "damping", &owner)?;
                    joint.damping = draw.applied_to(c, 0.0, false, "a damping")?;
                }
            }
        }
        Quantity::MicrophonePosition { site, axis } => {
            draw.check_microphone(site, microphones)?;
            let sites: Vec<String> = scene.sites.iter().map(|s| s.name.clone()).collect();
            for s in draw.matching(site, &sites, "site")? {
                let p = &mut scene.sites[s].pose.translation.vector[*axis];
                *p = draw.spread.apply(*p, draw.value);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::{Assets, TaskId, Variation};
    use std::path::Path;

    fn draws(text: &str) -> Vec<Draw> {
        let v = Variation::parse(Path::new("t.toml"), text).unwrap();
        v.resolve(&v.draw(0)).unwrap()
    }

    fn body(s: &Scene, name: &str) -> usize {
        s.body(name).unwrap()
    }

    fn geom(s: &Scene, name: &str) -> usize {
        let b = body(s, name);
        s.geoms.iter().position(|g| g.body == b).unwrap()
    }

    fn joint<'a>(s: &'a Scene, name: &str) -> &'a crate::Joint {
        s.bodies
            .iter()
            .flat_map(|b| &b.joints)
            .find(|j| j.name == name)
            .unwrap()
    }

    /// Each parameter acts on the description where it says, row by row: the value read, and
    /// the draw (a factor, or for the microphone an offset in m).
    #[test]
    fn each_draw_changes_the_description_where_it_says() {
        let scene = crate::assemble(&TaskId::Swatting.spec(), &Assets::Embedded).unwrap();
        let mics = ["mic_board_left", "mic_board_right"];
        type Read = fn(&Scene) -> f64;
        let rows: [(&str, Read, f64); 8] = [
            (
                "mass:swatter_blade",
                |s| s.bodies[body(s, "swatter_blade")].inertial.mass,
                1.2,
            ),
            (
                "mass:swatter_blade",
                |s| s.bodies[body(s, "swatter_blade")].inertial.tensor[(1, 1)],
                1.2,
            ),
            (
                "friction:swat_board",
                |s| s.geoms[geom(s, "swat_board")].contact.friction[0],
                0.75,
            ),
            (
                "contact-timeconst:swatter_blade",
                |s| s.geoms[geom(s, "swatter_blade")].contact.solref[0],
                1.1,
            ),
            (
                "contact-dampratio:swatter_blade",
                |s| s.geoms[geom(s, "swatter_blade")].contact.solref[1],
                0.7,
            ),
            (
                "joint-stiffness:swatter_bend*",
                |s| joint(s, "swatter_bend2").stiffness,
                1.3,
            ),
            (
                "joint-damping:swatter_bend*",
                |s| joint(s, "swatter_bend2").damping,
                2.0,
            ),
            (
                "mic-y:mic_board_left",
                |s| {
                    s.sites
                        .iter()
                        .find(|x| x.name == "mic_board_left")
                        .unwrap()
                        .pose
                        .translation
                        .y
                },
                0.01,
            ),
        ];
        for (name, read, draw) in rows {
            let offset = name.starts_with("mic");
            let spread = if offset { "offset" } else { "scale" };
            let text = format!("[randomize]\n\"{name}\" = {{ {spread} = [{draw}, {draw}] }}\n");
            let varied = varied(&scene, &draws(&text), &mics).unwrap();
            let (before, after) = (read(&scene), read(&varied));
            let expected = if offset { before + draw } else { before * draw };
            assert!(
                (after - expected).abs() <= 1e-12 * expected.abs().max(1.0),
                "{name}: {before} -> {after}, not {expected}"
            );
        }
    }

    #[test]
    fn a_name_the_scene_lacks_is_refused_listing_what_it_has() {
        let scene = crate::assemble(&TaskId::Swatting.spec(), &Assets::Embedded).unwrap();
        let mics = ["mic_board_left", "mic_board_right"];
        let refused = |text: &str| varied(&scene, &draws(text), &mics).unwrap_err().to_string();
        let e = refused("[randomize]\n\"mass:nothing*\" = { scale = [2.0, 2.0] }\n");
        assert!(
            e.contains("mass:nothing*") && e.contains("swatter_blade"),
            "{e}"
        );
        let e = refused("[randomize]\n\"mic-x:swatter_tip\" = { offset = [0.0, 0.0] }\n");
        assert!(e.contains("not one of the task's microphones"), "{e}");
        let e = refused("[randomize]\n\"mass:swatter_blade\" = { offset = [-1.0, -1.0] }\n");
        assert!(e.contains("out of its range"), "{e}");
    }
}
