//! A URDF robot read into a [`Scene`] as MuJoCo imports it: each link a body (none fused),
//! the root link on the world body, a link's `<inertial>` its mass, its `<collision>` shapes
//! geoms that touch (MuJoCo's default contact parameters) and its `<visual>` shapes geoms that
//! do not. Revolute, continuous, prismatic and fixed joints are read; meshes, floating and
//! planar joints and joint friction are errors that name them.

use crate::numbers::{File, pose, without_comments};
use crate::{Body, ContactParams, Geom, Inertial, Joint, JointKind, Scene, SceneError, Shape};
use nalgebra::{Isometry3, Matrix3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(tag))
}

/// Reads `text`; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Scene, SceneError> {
    let f = File(file);
    let text = without_comments(text);
    let doc = roxmltree::Document::parse(&text).map_err(|error| SceneError::Xml {
        file: file.to_string(),
        error,
    })?;
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(f.malformed("the root element is not <robot>"));
    }
    let links: Vec<roxmltree::Node> = robot
        .children()
        .filter(|n| n.has_tag_name("link"))
        .collect();
    let joints: Vec<roxmltree::Node> = robot
        .children()
        .filter(|n| n.has_tag_name("joint"))
        .collect();
    let link_named = |name: &str| {
        links
            .iter()
            .copied()
            .find(|l| l.attribute("name") == Some(name))
    };
    // Each link's joints to its children, in the file's order, and its parent joint.
    let mut children: HashMap<&str, Vec<roxmltree::Node>> = HashMap::new();
    let mut has_parent: HashMap<&str, &str> = HashMap::new();
    for joint in &joints {
        let name = joint.attribute("name").unwrap_or("");
        let end = |tag: &str| {
            child(*joint, tag)
                .and_then(|n| n.attribute("link"))
                .ok_or_else(|| f.malformed(format!("joint {name:?} has no {tag} link")))
        };
        let (parent, kid) = (end("parent")?, end("child")?);
        for link in [parent, kid] {
            if link_named(link).is_none() {
                return Err(f.malformed(format!(
                    "joint {name:?} names the link {link:?}, which is not defined"
                )));
            }
        }
        if let Some(other) = has_parent.insert(kid, parent) {
            return Err(f.malformed(format!(
                "the link {kid:?} has two parents, {other:?} and {parent:?}"
            )));
        }
        children.entry(parent).or_default().push(*joint);
    }
    let roots: Vec<&str> = links
        .iter()
        .filter_map(|l| l.attribute("name"))
        .filter(|n| !has_parent.contains_key(n))
        .collect();
    let [root] = roots.as_slice() else {
        return Err(f.malformed(format!(
            "the robot has {} root links ({roots:?}), not one",
            roots.len()
        )));
    };
    let mut scene = Scene {
        bodies: vec![Body {
            name: "world".into(),
            parent: None,
            pose: Isometry3::identity(),
            joints: Vec::new(),
            inertial: Inertial::ZERO,
        }],
        geoms: Vec::new(),
        sites: Vec::new(),
    };
    // Depth first from the root, children in the file's order.
    let mut stack: Vec<(&str, usize, Isometry3<f64>, Option<Joint>)> =
        vec![(root, 0, Isometry3::identity(), None)];
    while let Some((name, parent, origin, joint)) = stack.pop() {
        let link = link_named(name).expect("checked above");
        let index = scene.bodies.len();
        scene.bodies.push(Body {
            name: name.to_string(),
            parent: Some(parent),
            pose: origin,
            joints: joint.into_iter().collect(),
            inertial: inertial(link, f)?,
        });
        read_geoms(link, index, f, &mut scene.geoms)?;
        for j in children.get(name).into_iter().flatten().rev() {
            let (origin, joint) = read_joint(*j, f)?;
            let kid = child(*j, "child")
                .and_then(|n| n.attribute("link"))
                .expect("checked above");
            stack.push((kid, index, origin, joint));
        }
    }
    Ok(scene)
}

/// An `<origin xyz rpy>`: roll, pitch and yaw about the fixed axes.
fn origin(
    node: Option<roxmltree::Node>,
    what: &str,
    f: File,
) -> Result<Isometry3<f64>, SceneError> {
    let Some(node) = node else {
        return Ok(Isometry3::identity());
    };
    let read = |key: &str| match node.attribute(key) {
        Some(text) => f.vector(text, &format!("{what}'s {key}")),
        None => Ok(Vector3::zeros()),
    };
    let (xyz, rpy) = (read("xyz")?, read("rpy")?);
    Ok(pose(
        xyz,
        UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z),
    ))
}

fn inertial(link: roxmltree::Node, f: File) -> Result<Inertial, SceneError> {
    let name = link.attribute("name").unwrap_or("");
    let Some(node) = child(link, "inertial") else {
        return Ok(Inertial::ZERO);
    };
    let what = format!("link {name:?}'s inertial");
    let frame = origin(child(node, "origin"), &what, f)?;
    let mass = child(node, "mass")
        .and_then(|m| m.attribute("value"))
        .ok_or_else(|| f.malformed(format!("{what} has no mass")))?;
    let mass = f.numbers(mass, Some(1), &format!("{what}'s mass"))?[0];
    let i = child(node, "inertia").ok_or_else(|| f.malformed(format!("{what} has no inertia")))?;
    let mut v = [0.0; 6];
    for (k, key) in ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
        .iter()
        .enumerate()
    {
        let text = i
            .attribute(*key)
            .ok_or_else(|| f.malformed(format!("{what} has no {key}")))?;
        v[k] = f.numbers(text, Some(1), &format!("{what}'s {key}"))?[0];
    }
    let own = Matrix3::new(v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5]);
    let r = frame.rotation.to_rotation_matrix();
    Ok(Inertial {
        mass,
        com: frame.translation.vector,
        tensor: r.matrix() * own * r.matrix().transpose(),
    })
}

fn read_geoms(
    link: roxmltree::Node,
    body: usize,
    f: File,
    geoms: &mut Vec<Geom>,
) -> Result<(), SceneError> {
    let link_name = link.attribute("name").unwrap_or("");
    let mut counts = HashMap::new();
    // In the file's order, as MuJoCo's import adds them.
    for node in link
        .children()
        .filter(|n| n.has_tag_name("collision") || n.has_tag_name("visual"))
    {
        let tag = node.tag_name().name();
        let contact = if tag == "collision" {
            ContactParams::DEFAULT
        } else {
            ContactParams {
                contype: 0,
                conaffinity: 0,
                ..ContactParams::DEFAULT
            }
        };
        let k = counts.entry(tag).and_modify(|k| *k += 1).or_insert(0);
        let what = format!("link {link_name:?}'s {tag} {k}");
        let pose = origin(child(node, "origin"), &what, f)?;
        let shape_node = child(node, "geometry")
            .and_then(|g| g.children().find(|c| c.is_element()))
            .ok_or_else(|| f.malformed(format!("{what} has no geometry")))?;
        let number = |key: &str| -> Result<f64, SceneError> {
            let text = shape_node
                .attribute(key)
                .ok_or_else(|| f.malformed(format!("{what}'s geometry has no {key}")))?;
            let v = f.numbers(text, Some(1), &format!("{what}'s {key}"))?[0];
            if v > 0.0 {
                Ok(v)
            } else {
                Err(f.malformed(format!("{what}'s {key} is not positive")))
            }
        };
        let shape = match shape_node.tag_name().name() {
            "box" => {
                let text = shape_node
                    .attribute("size")
                    .ok_or_else(|| f.malformed(format!("{what}'s box has no size")))?;
                let s = f.vector(text, &format!("{what}'s size"))?;
                if s.iter().any(|v| *v <= 0.0) {
                    return Err(f.malformed(format!("{what}'s size is not positive")));
                }
                Shape::Box {
                    half: [s.x / 2.0, s.y / 2.0, s.z / 2.0],
                }
            }
            "cylinder" => Shape::Cylinder {
                radius: number("radius")?,
                half_length: number("length")? / 2.0,
            },
            "sphere" => Shape::Sphere {
                radius: number("radius")?,
            },
            other => return Err(f.unsupported(format!("{what}: a {other}"))),
        };
        geoms.push(Geom {
            name: node.attribute("name").unwrap_or("").to_string(),
            body,
            pose,
            shape,
            contact,
        });
    }
    Ok(())
}

/// The child link's pose in its parent's frame, and the joint that moves it (none if fixed).
fn read_joint(
    node: roxmltree::Node,
    f: File,
) -> Result<(Isometry3<f64>, Option<Joint>), SceneError> {
    let name = node.attribute("name").unwrap_or("").to_string();
    let what = format!("joint {name:?}");
    let frame = origin(child(node, "origin"), &what, f)?;
    let kind = match node.attribute("type").unwrap_or("") {
        "fixed" => return Ok((frame, None)),
        "revolute" | "continuous" => JointKind::Hinge,
        "prismatic" => JointKind::Slide,
        other => return Err(f.unsupported(format!("{what} of type {other:?}"))),
    };
    let axis = match child(node, "axis").and_then(|a| a.attribute("xyz")) {
        Some(text) => f.vector(text, &format!("{what}'s axis"))?,
        None => Vector3::x(),
    };
    let axis =
        Unit::try_new(axis, 1e-12).ok_or_else(|| f.malformed(format!("{what}'s axis is zero")))?;
    let range = match (node.attribute("type"), child(node, "limit")) {
        (Some("continuous"), _) => None,
        (_, Some(limit)) => {
            let read = |key: &str| match limit.attribute(key) {
                Some(text) => Ok(f.numbers(text, Some(1), &format!("{what}'s {key}"))?[0]),
                None => Ok(0.0),
            };
            let (lower, upper) = (read("lower")?, read("upper")?);
            if lower >= upper {
                return Err(f.malformed(format!("{what}'s limits [{lower}, {upper}] are empty")));
            }
            Some([lower, upper])
        }
        (_, None) => return Err(f.malformed(format!("{what} has no limit"))),
    };
    let mut damping = 0.0;
    if let Some(dynamics) = child(node, "dynamics") {
        if let Some(text) = dynamics.attribute("damping") {
            damping = f.numbers(text, Some(1), &format!("{what}'s damping"))?[0];
        }
        if let Some(text) = dynamics.attribute("friction")
            && f.numbers(text, Some(1), &format!("{what}'s friction"))?[0] != 0.0
        {
            return Err(f.unsupported(format!("{what}'s dry friction")));
        }
    }
    Ok((
        frame,
        Some(Joint {
            name,
            kind,
            anchor: Vector3::zeros(),
            axis,
            range,
            stiffness: 0.0,
            damping,
            armature: 0.0,
        }),
    ))
}
