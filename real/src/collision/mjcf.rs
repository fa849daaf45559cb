//! The rigid shapes of a MuJoCo description (a work cell, or a tool): every geom of the
//! world body and of bodies fixed to it, posed through their bodies, with the defaults of their
//! classes. Bodies on joints are what the task makes move or ring (beads, jingles, a swatter's
//! shaft, the rope ball, a hinged lid): they are left out, since touching the cell is their
//! job. Only what these descriptions use is read (pos, euler in radians or degrees, quat,
//! fromto; box, cylinder, capsule, sphere, plane; default classes); anything else that could
//! place a shape (`include`, `replicate`, other orientations, Euler sequences or geom types) is
//! an error that names it, not a shape ignored.

use super::{CollisionError, Primitive, Shape};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::HashMap;

fn numbers(text: &str, what: &str) -> Result<Vec<f64>, CollisionError> {
    let n = text.split_whitespace().count();
    super::numbers(text, n, what)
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
/// intrinsic x-y-z, in the compiler's unit: `degree` unless it says `radian`) or `quat`
/// (w x y z).
fn frame(
    attrs: &HashMap<String, String>,
    what: &str,
    degrees: bool,
) -> Result<Isometry3<f64>, CollisionError> {
    let pos = match attrs.get("pos") {
        Some(p) => exactly(numbers(p, what)?, 3, &format!("{what}'s pos"))?,
        None => vec![0.0; 3],
    };
    let rotation = if let Some(e) = attrs.get("euler") {
        let mut e = exactly(numbers(e, what)?, 3, &format!("{what}'s euler"))?;
        if degrees {
            e.iter_mut().for_each(|a| *a = a.to_radians());
        }
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), e[0])
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), e[1])
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), e[2])
    } else if let Some(q) = attrs.get("quat") {
        let q = exactly(numbers(q, what)?, 4, &format!("{what}'s quat"))?;
        let q = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
        if q.norm() < 1e-9 {
            return Err(CollisionError::Malformed(format!("{what}'s quat is zero")));
        }
        UnitQuaternion::from_quaternion(q)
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
    let compiler = root.children().find(|c| c.has_tag_name("compiler"));
    // MuJoCo's default unit is the degree.
    let degrees = compiler.and_then(|c| c.attribute("angle")) != Some("radian");
    if let Some(seq) = compiler.and_then(|c| c.attribute("eulerseq"))
        && seq != "xyz"
    {
        return Err(CollisionError::Unsupported(format!(
            "{file}: eulerseq {seq:?} (the check reads MuJoCo's default, xyz)"
        )));
    }
    for tag in ["include", "replicate"] {
        if doc.descendants().any(|n| n.has_tag_name(tag)) {
            return Err(CollisionError::Unsupported(format!("{file}: <{tag}>")));
        }
    }
    let classes = defaults(root);
    let world = root
        .children()
        .find(|c| c.has_tag_name("worldbody"))
        .ok_or_else(|| CollisionError::Malformed(format!("{file} has no worldbody")))?;
    let mut shapes = Vec::new();
    let mut bodies = HashMap::new();
    let context = Context {
        file,
        classes: &classes,
        degrees,
    };
    walk(
        world,
        Isometry3::identity(),
        "main",
        "world",
        &context,
        &mut shapes,
        &mut bodies,
    )?;
    Ok((shapes, bodies))
}

/// What every element of one file is read with.
struct Context<'a> {
    file: &'a str,
    classes: &'a HashMap<String, HashMap<String, String>>,
    degrees: bool,
}

fn walk(
    node: roxmltree::Node,
    pose: Isometry3<f64>,
    class: &str,
    body: &str,
    cx: &Context,
    shapes: &mut Vec<Shape>,
    bodies: &mut BodyPoses,
) -> Result<(), CollisionError> {
    let file = cx.file;
    for child in node.children().filter(|c| c.is_element()) {
        let own = attributes(child);
        match child.tag_name().name() {
            "geom" => {
                let class = own.get("class").map_or(class, String::as_str);
                let mut attrs = match cx.classes.get(class) {
                    Some(defaults) => defaults.clone(),
                    None if class == "main" => HashMap::new(),
                    None => {
                        return Err(CollisionError::Malformed(format!(
                            "{file}: a geom of class {class:?}, which no default defines"
                        )));
                    }
                };
                attrs.extend(own);
                let k = shapes.len();
                let name = attrs
                    .get("name")
                    .cloned()
                    .unwrap_or_else(|| format!("{body}#{k}"));
                let what = format!("{file}: geom {name}");
                shapes.push(geom(&attrs, pose, &name, body, &what, cx.degrees)?);
            }
            "body" | "frame" => {
                let named = own.get("name").cloned();
                let name = named.clone().unwrap_or_else(|| body.to_string());
                let what = format!("{file}: {} {name}", child.tag_name().name());
                let moves = child
                    .children()
                    .any(|c| c.has_tag_name("joint") || c.has_tag_name("freejoint"));
                let pose = pose * frame(&own, &what, cx.degrees)?;
                // Only a named body can be found by name (an unnamed one is its parent's part).
                if let Some(n) = named.filter(|_| child.has_tag_name("body")) {
                    bodies.insert(n, pose);
                }
                if moves {
                    continue;
                }
                let class = own
                    .get("childclass")
                    .map_or(class, String::as_str)
                    .to_string();
                walk(child, pose, &class, &name, cx, shapes, bodies)?;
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
    degrees: bool,
) -> Result<Shape, CollisionError> {
    let size = attrs
        .get("size")
        .map(|s| numbers(s, &format!("{what}'s size")))
        .transpose()?
        .unwrap_or_default();
    let size_at = |i: usize| match size.get(i).copied() {
        Some(v) if v > 0.0 => Ok(v),
        Some(v) => Err(CollisionError::Malformed(format!(
            "{what}'s size {i} is {v}, not positive"
        ))),
        None => Err(CollisionError::Malformed(format!(
            "{what}'s size has no value {i}"
        ))),
    };
    let kind = attrs.get("type").map_or("sphere", String::as_str);
    let mut pose = parent * frame(attrs, what, degrees)?;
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
