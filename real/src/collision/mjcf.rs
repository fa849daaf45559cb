//! The rigid shapes of a MuJoCo description (a work cell, or a tool): every geom of the
//! world body and of bodies fixed to it, posed through their bodies, with the defaults of their
//! classes. Bodies on joints are what the task makes move or ring (beads, jingles, a swatter's
//! shaft, the rope ball, a hinged lid): they are left out, since touching the cell is their
//! job. Only what these descriptions use is read (pos, euler, quat, fromto; box, cylinder,
//! capsule, sphere, plane); anything else is an error that names it, not a shape ignored.

use super::{CollisionError, Primitive, Shape};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::HashMap;

fn numbers(text: &str, what: &str) -> Result<Vec<f64>, CollisionError> {
    let v: Vec<f64> = text
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|_| CollisionError::Malformed(format!("{what} {text:?}")))?;
    if v.iter().any(|x: &f64| !x.is_finite()) {
        return Err(CollisionError::Malformed(format!("{what} {text:?}")));
    }
    Ok(v)
}

fn exactly(v: Vec<f64>, n: usize, what: &str) -> Result<Vec<f64>, CollisionError> {
    if v.len() == n {
        Ok(v)
    } else {
        Err(CollisionError::Malformed(format!(
            "{what}: {n} numbers, not {}",
            v.len()
        )))
    }
}

/// A frame's pose in its parent from `pos` and one of `euler` (MuJoCo's default sequence,
/// intrinsic x-y-z, radians as these files' compilers say) or `quat` (w x y z).
fn frame(attrs: &HashMap<String, String>, what: &str) -> Result<Isometry3<f64>, CollisionError> {
    let pos = match attrs.get("pos") {
        Some(p) => exactly(numbers(p, what)?, 3, &format!("{what}'s pos"))?,
        None => vec![0.0; 3],
    };
    let rotation = if let Some(e) = attrs.get("euler") {
        let e = exactly(numbers(e, what)?, 3, &format!("{what}'s euler"))?;
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), e[0])
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), e[1])
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), e[2])
    } else if let Some(q) = attrs.get("quat") {
        let q = exactly(numbers(q, what)?, 4, &format!("{what}'s quat"))?;
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
    } else {
        UnitQuaternion::identity()
    };
    for unsupported in ["axisangle", "xyaxes", "zaxis"] {
        if attrs.contains_key(unsupported) {
            return Err(CollisionError::Unsupported(format!(
                "{what}'s {unsupported} (the check reads pos, euler and quat)"
            )));
        }
    }
    Ok(Isometry3::from_parts(
        Translation3::new(pos[0], pos[1], pos[2]),
        rotation,
    ))
}

fn attributes(node: roxmltree::Node) -> HashMap<String, String> {
    node.attributes()
        .map(|a| (a.name().to_string(), a.value().to_string()))
        .collect()
}

/// Each default class's geom attributes, its parents' merged under its own.
fn defaults(root: roxmltree::Node) -> HashMap<String, HashMap<String, String>> {
    fn walk(
        node: roxmltree::Node,
        inherited: &HashMap<String, String>,
        out: &mut HashMap<String, HashMap<String, String>>,
    ) {
        let class = node.attribute("class").unwrap_or("main").to_string();
        let mut geom = inherited.clone();
        if let Some(g) = node.children().find(|c| c.has_tag_name("geom")) {
            geom.extend(attributes(g));
        }
        for child in node.children().filter(|c| c.has_tag_name("default")) {
            walk(child, &geom, out);
        }
        out.insert(class, geom);
    }
    let mut out = HashMap::new();
    for d in root.children().filter(|c| c.has_tag_name("default")) {
        walk(d, &HashMap::new(), &mut out);
    }
    out
}

/// Every body's pose in the world frame, by name.
pub(crate) type BodyPoses = HashMap<String, Isometry3<f64>>;

/// The rigid shapes of `text`, posed in its world frame, and the poses of its bodies by name.
pub(crate) fn parse(text: &str, file: &str) -> Result<(Vec<Shape>, BodyPoses), CollisionError> {
    let text = super::without_comments(text);
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| CollisionError::Malformed(format!("{file}: {e}")))?;
    let root = doc.root_element();
    if let Some(c) = root.children().find(|c| c.has_tag_name("compiler"))
        && c.attribute("angle") != Some("radian")
    {
        return Err(CollisionError::Unsupported(format!(
            "{file}: angles in degrees (the check reads compiler angle=\"radian\")"
        )));
    }
    let classes = defaults(root);
    let world = root
        .children()
        .find(|c| c.has_tag_name("worldbody"))
        .ok_or_else(|| CollisionError::Malformed(format!("{file} has no worldbody")))?;
    let mut shapes = Vec::new();
    let mut bodies = HashMap::new();
    walk(
        world,
        Isometry3::identity(),
        "main",
        "world",
        file,
        &classes,
        &mut shapes,
        &mut bodies,
    )?;
    Ok((shapes, bodies))
}

#[allow(clippy::too_many_arguments)]
fn walk(
    node: roxmltree::Node,
    pose: Isometry3<f64>,
    class: &str,
    body: &str,
    file: &str,
    classes: &HashMap<String, HashMap<String, String>>,
    shapes: &mut Vec<Shape>,
    bodies: &mut HashMap<String, Isometry3<f64>>,
) -> Result<(), CollisionError> {
    for child in node.children().filter(|c| c.is_element()) {
        let own = attributes(child);
        match child.tag_name().name() {
            "geom" => {
                let class = own.get("class").map_or(class, String::as_str);
                let mut attrs = classes.get(class).cloned().unwrap_or_default();
                attrs.extend(own);
                let k = shapes.len();
                let name = attrs
                    .get("name")
                    .cloned()
                    .unwrap_or_else(|| format!("{body}#{k}"));
                let what = format!("{file}: geom {name}");
                shapes.push(geom(&attrs, pose, &name, body, &what)?);
            }
            "body" | "frame" => {
                let name = own.get("name").cloned().unwrap_or_else(|| body.to_string());
                let what = format!("{file}: {} {name}", child.tag_name().name());
                let moves = child
                    .children()
                    .any(|c| c.has_tag_name("joint") || c.has_tag_name("freejoint"));
                let pose = pose * frame(&own, &what)?;
                if child.has_tag_name("body") {
                    bodies.insert(name.clone(), pose);
                }
                if moves {
                    continue;
                }
                let class = own
                    .get("childclass")
                    .map_or(class, String::as_str)
                    .to_string();
                walk(child, pose, &class, &name, file, classes, shapes, bodies)?;
            }
            _ => {}
        }
    }
    Ok(())
}

fn geom(
    attrs: &HashMap<String, String>,
    parent: Isometry3<f64>,
    name: &str,
    body: &str,
    what: &str,
) -> Result<Shape, CollisionError> {
    let size = attrs
        .get("size")
        .map(|s| numbers(s, &format!("{what}'s size")))
        .transpose()?
        .unwrap_or_default();
    let size_at = |i: usize| {
        size.get(i)
            .copied()
            .ok_or_else(|| CollisionError::Malformed(format!("{what}'s size has no value {i}")))
    };
    let kind = attrs.get("type").map_or("sphere", String::as_str);
    let mut pose = parent * frame(attrs, what)?;
    // `fromto` places a capsule or cylinder between two points, whatever pos and euler say.
    let mut half_from_to = None;
    if let Some(ft) = attrs.get("fromto") {
        let v = exactly(numbers(ft, what)?, 6, &format!("{what}'s fromto"))?;
        let (a, b) = (
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        );
        let axis = b - a;
        let rotation =
            UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            });
        let mid = (a + b) / 2.0;
        pose = parent * Isometry3::from_parts(Translation3::from(mid), rotation);
        half_from_to = Some(axis.norm() / 2.0);
    }
    let primitive = match kind {
        "box" => Primitive::Box {
            half: [size_at(0)?, size_at(1)?, size_at(2)?],
        },
        "sphere" => Primitive::Sphere {
            radius: size_at(0)?,
        },
        "cylinder" => Primitive::Cylinder {
            radius: size_at(0)?,
            half_length: half_from_to.map_or_else(|| size_at(1), Ok)?,
        },
        "capsule" => Primitive::Capsule {
            radius: size_at(0)?,
            half_length: half_from_to.map_or_else(|| size_at(1), Ok)?,
        },
        "plane" => Primitive::Plane,
        other => {
            return Err(CollisionError::Unsupported(format!(
                "{what}: a {other} (the check takes boxes, cylinders, capsules, spheres and planes)"
            )));
        }
    };
    Ok(Shape {
        name: name.to_string(),
        body: body.to_string(),
        pose,
        primitive,
    })
}
