//! The arm's collision shapes and joint chain from the URDF: each link's `<collision>`
//! primitives, and the joints from `base_link` to `tool0`, so that the pre-flight check poses
//! the same shapes the simulator collides.

use super::{CollisionError, Primitive, Shape};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

/// One joint of the chain: its origin in the parent link and, if it moves, its axis.
#[derive(Clone, Debug)]
pub(crate) struct ChainJoint {
    pub(crate) child: String,
    pub(crate) origin: Isometry3<f64>,
    pub(crate) axis: Option<Unit<Vector3<f64>>>,
}

#[derive(Clone)]
pub(crate) struct Arm {
    /// From `base_link` out to `tool0`.
    pub(crate) chain: Vec<ChainJoint>,
    /// Each link's shapes, in its frame.
    pub(crate) shapes: Vec<Shape>,
}

/// `text` as `n` numbers; an absent attribute is `default`, if it has one.
fn numbers(
    text: Option<&str>,
    n: usize,
    what: &str,
    default: Option<&[f64]>,
) -> Result<Vec<f64>, CollisionError> {
    match (text, default) {
        (Some(text), _) => super::numbers(text, n, what),
        (None, Some(d)) => Ok(d.to_vec()),
        (None, None) => Err(CollisionError::Malformed(format!("{what} is missing"))),
    }
}

/// An `<origin xyz rpy>`: URDF's roll, pitch, yaw about the fixed axes.
fn origin(node: Option<roxmltree::Node>, what: &str) -> Result<Isometry3<f64>, CollisionError> {
    let Some(node) = node else {
        return Ok(Isometry3::identity());
    };
    let xyz = numbers(
        node.attribute("xyz"),
        3,
        &format!("{what}'s xyz"),
        Some(&[0.0; 3]),
    )?;
    let rpy = numbers(
        node.attribute("rpy"),
        3,
        &format!("{what}'s rpy"),
        Some(&[0.0; 3]),
    )?;
    Ok(Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    ))
}

fn child<'a>(node: roxmltree::Node<'a, 'a>, tag: &str) -> Option<roxmltree::Node<'a, 'a>> {
    node.children().find(|c| c.has_tag_name(tag))
}

pub(crate) fn parse(text: &str) -> Result<Arm, CollisionError> {
    let text = super::without_comments(text);
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| CollisionError::Malformed(format!("the URDF: {e}")))?;
    let robot = doc.root_element();
    let mut shapes = Vec::new();
    for link in robot.children().filter(|n| n.has_tag_name("link")) {
        let name = link.attribute("name").unwrap_or("?").to_string();
        for (k, c) in link
            .children()
            .filter(|n| n.has_tag_name("collision"))
            .enumerate()
        {
            let what = format!("link {name}'s collision {k}");
            let pose = origin(child(c, "origin"), &what)?;
            let geometry = child(c, "geometry")
                .and_then(|g| g.children().find(|n| n.is_element()))
                .ok_or_else(|| CollisionError::Malformed(format!("{what} has no geometry")))?;
            let number = |attr: &str| -> Result<f64, CollisionError> {
                let v = numbers(
                    geometry.attribute(attr),
                    1,
                    &format!("{what}'s {attr}"),
                    None,
                )?[0];
                if v > 0.0 {
                    Ok(v)
                } else {
                    Err(CollisionError::Malformed(format!("{what}'s {attr} is {v}")))
                }
            };
            let primitive = match geometry.tag_name().name() {
                "cylinder" => Primitive::Cylinder {
                    radius: number("radius")?,
                    half_length: number("length")? / 2.0,
                },
                "sphere" => Primitive::Sphere {
                    radius: number("radius")?,
                },
                "box" => {
                    let s = numbers(
                        geometry.attribute("size"),
                        3,
                        &format!("{what}'s size"),
                        None,
                    )?;
                    if s.iter().any(|&x| x <= 0.0) {
                        return Err(CollisionError::Malformed(format!("{what}'s size {s:?}")));
                    }
                    Primitive::Box {
                        half: [s[0] / 2.0, s[1] / 2.0, s[2] / 2.0],
                    }
                }
                other => {
                    return Err(CollisionError::Unsupported(format!(
                        "{what}: a {other} (the check takes boxes, cylinders and spheres)"
                    )));
                }
            };
            shapes.push(Shape {
                name: format!("{name}#{k}"),
                body: name.clone(),
                pose,
                primitive,
            });
        }
    }
    // The chain, from base_link out to tool0, joint by joint.
    let joints: Vec<roxmltree::Node> = robot
        .children()
        .filter(|n| n.has_tag_name("joint"))
        .collect();
    let mut chain = Vec::new();
    let mut link = "base_link".to_string();
    while link != "tool0" {
        // base_link's child frame `base` is a side branch: follow the arm.
        let joint = joints
            .iter()
            .find(|j| {
                child(**j, "parent").and_then(|p| p.attribute("link")) == Some(link.as_str())
                    && child(**j, "child").and_then(|c| c.attribute("link")) != Some("base")
            })
            .ok_or_else(|| {
                CollisionError::Malformed(format!("the URDF's chain ends at {link}, before tool0"))
            })?;
        let what = format!("joint {}", joint.attribute("name").unwrap_or("?"));
        let next = child(*joint, "child")
            .and_then(|c| c.attribute("link"))
            .ok_or_else(|| CollisionError::Malformed(format!("{what} has no child")))?
            .to_string();
        let axis = match joint.attribute("type") {
            Some("fixed") => None,
            Some("revolute") | Some("continuous") => {
                // URDF's default axis is x.
                let a = numbers(
                    child(*joint, "axis").and_then(|a| a.attribute("xyz")),
                    3,
                    &format!("{what}'s axis"),
                    Some(&[1.0, 0.0, 0.0]),
                )?;
                Some(
                    Unit::try_new(Vector3::new(a[0], a[1], a[2]), 1e-9).ok_or_else(|| {
                        CollisionError::Malformed(format!("{what}'s axis is zero"))
                    })?,
                )
            }
            other => {
                return Err(CollisionError::Unsupported(format!(
                    "{what} of type {other:?}"
                )));
            }
        };
        chain.push(ChainJoint {
            child: next.clone(),
            origin: origin(child(*joint, "origin"), &what)?,
            axis,
        });
        link = next;
        if chain.len() > 64 {
            return Err(CollisionError::Malformed("the URDF's chain loops".into()));
        }
    }
    let moving = chain.iter().filter(|j| j.axis.is_some()).count();
    if moving != 6 {
        return Err(CollisionError::Malformed(format!(
            "the URDF's chain from base_link to tool0 has {moving} moving joints, not the UR10's 6"
        )));
    }
    Ok(Arm { chain, shapes })
}
