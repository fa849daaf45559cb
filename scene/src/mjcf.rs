//! A MuJoCo (MJCF) description, a work cell or a tool, read into a [`Scene`] whose first body
//! is the file's world body.
//!
//! What is read: `compiler` (`angle`, `eulerseq` xyz), `default` classes of geoms, joints and
//! sites with their inheritance, `class` and `childclass`; bodies (`pos`, `quat`, `euler`), geoms
//! (box, sphere, capsule, cylinder, plane; `pos`, `quat`, `euler`, `fromto`; `mass` or
//! `density`; the contact parameters), joints (hinge, slide, ball; `pos`, `axis`, `range`,
//! `limited`, `stiffness`, `damping`, `armature`) and sites. Colours and groups are looks, and
//! ignored; everything else is an error that names it.

use crate::inertia::{moments, volume};
use crate::numbers::{File, pose, without_comments, z_onto};
use crate::{
    Body, ContactParams, Geom, Inertial, Joint, JointKind, Scene, SceneError, Shape, Site,
};
use nalgebra::{Isometry3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;

/// One element's attributes.
type Attributes = HashMap<String, String>;

/// Per class, the default attributes of each element kind (`geom`, `joint`, `site`).
type Classes = HashMap<String, HashMap<String, Attributes>>;

/// Attributes that only change how a thing looks.
const LOOKS: [&str; 3] = ["rgba", "group", "material"];
const GEOM: [&str; 16] = [
    "name",
    "class",
    "type",
    "size",
    "pos",
    "quat",
    "euler",
    "fromto",
    "contype",
    "conaffinity",
    "condim",
    "friction",
    "solref",
    "solimp",
    "density",
    "mass",
];
const JOINT: [&str; 10] = [
    "name",
    "class",
    "type",
    "axis",
    "pos",
    "range",
    "limited",
    "stiffness",
    "damping",
    "armature",
];
const SITE: [&str; 7] = ["name", "class", "type", "size", "pos", "quat", "euler"];
const BODY: [&str; 5] = ["name", "pos", "quat", "euler", "childclass"];

/// Reads `text`; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Scene, SceneError> {
    let f = File(file);
    let text = without_comments(text);
    let doc = roxmltree::Document::parse(&text).map_err(|error| SceneError::Xml {
        file: file.to_string(),
        error,
    })?;
    let root = doc.root_element();
    if !root.has_tag_name("mujoco") {
        return Err(f.malformed("the root element is not <mujoco>"));
    }
    let mut degrees = true;
    let mut classes = Classes::new();
    let mut world = None;
    for child in root.children().filter(|c| c.is_element()) {
        match child.tag_name().name() {
            "compiler" => {
                for a in child.attributes() {
                    match (a.name(), a.value()) {
                        ("angle", "radian") => degrees = false,
                        ("angle", "degree") => degrees = true,
                        ("eulerseq", "xyz") => {}
                        (name, value) => {
                            return Err(f.unsupported(format!("<compiler {name}={value:?}>")));
                        }
                    }
                }
            }
            "default" => read_defaults(child, &HashMap::new(), &mut classes, f)?,
            "worldbody" => world = Some(child),
            "visual" | "statistic" => {}
            other => return Err(f.unsupported(format!("<{other}>"))),
        }
    }
    let world = world.ok_or_else(|| f.malformed("there is no <worldbody>"))?;
    let mut reader = Reader {
        file: f,
        degrees,
        classes,
        scene: Scene {
            bodies: vec![Body {
                name: "world".into(),
                parent: None,
                pose: Isometry3::identity(),
                joints: Vec::new(),
                inertial: Inertial::ZERO,
            }],
            geoms: Vec::new(),
            sites: Vec::new(),
        },
    };
    reader.body_content(world, 0, "main")?;
    Ok(reader.scene)
}

/// Reads a `<default>` element and its nested classes into `classes`, each class's attributes
/// merged over its parent's (`inherited`).
fn read_defaults(
    node: roxmltree::Node,
    inherited: &HashMap<String, Attributes>,
    classes: &mut Classes,
    f: File,
) -> Result<(), SceneError> {
    let class = node.attribute("class").unwrap_or("main").to_string();
    let mut own = inherited.clone();
    for child in node.children().filter(|c| c.is_element()) {
        let tag = child.tag_name().name();
        match tag {
            "default" => {}
            "geom" | "joint" | "site" => {
                own.entry(tag.to_string())
                    .or_default()
                    .extend(attributes(child));
            }
            other => return Err(f.unsupported(format!("defaults of <{other}> (class {class})"))),
        }
    }
    for child in node.children().filter(|c| c.has_tag_name("default")) {
        read_defaults(child, &own, classes, f)?;
    }
    if classes.insert(class.clone(), own).is_some() {
        return Err(f.malformed(format!("the default class {class:?} is defined twice")));
    }
    Ok(())
}

fn attributes(node: roxmltree::Node) -> Attributes {
    node.attributes()
        .map(|a| (a.name().to_string(), a.value().to_string()))
        .collect()
}

struct Reader<'a> {
    file: File<'a>,
    degrees: bool,
    classes: Classes,
    scene: Scene,
}

impl Reader<'_> {
    /// An element's attributes over its class's defaults; anything not in `known` (nor a look)
    /// is an error.
    fn resolved(
        &self,
        node: roxmltree::Node,
        class: &str,
        known: &[&str],
        what: &str,
    ) -> Result<Attributes, SceneError> {
        let tag = node.tag_name().name();
        let own = attributes(node);
        let class = own.get("class").map_or(class, String::as_str);
        let mut all = match self.classes.get(class) {
            Some(defaults) => defaults.get(tag).cloned().unwrap_or_default(),
            None if class == "main" => Attributes::new(),
            None => {
                return Err(self.file.malformed(format!(
                    "{what} has class {class:?}, which no default defines"
                )));
            }
        };
        all.extend(own);
        if let Some(unknown) = all
            .keys()
            .find(|k| !known.contains(&k.as_str()) && !LOOKS.contains(&k.as_str()))
        {
            return Err(self
                .file
                .unsupported(format!("{what}'s attribute {unknown:?}")));
        }
        Ok(all)
    }

    fn number(
        &self,
        attrs: &Attributes,
        key: &str,
        default: f64,
        what: &str,
    ) -> Result<f64, SceneError> {
        match attrs.get(key) {
            Some(text) => Ok(self
                .file
                .numbers(text, Some(1), &format!("{what}'s {key}"))?[0]),
            None => Ok(default),
        }
    }

    fn bits(
        &self,
        attrs: &Attributes,
        key: &str,
        default: u32,
        what: &str,
    ) -> Result<u32, SceneError> {
        match attrs.get(key) {
            Some(text) => text.trim().parse().map_err(|_| {
                self.file
                    .malformed(format!("{what}'s {key} {text:?} is not a bit mask"))
            }),
            None => Ok(default),
        }
    }

    /// The pose an element's `pos` and `quat` or `euler` give, in its parent's frame.
    fn frame(&self, attrs: &Attributes, what: &str) -> Result<Isometry3<f64>, SceneError> {
        let f = self.file;
        let position = match attrs.get("pos") {
            Some(p) => f.vector(p, &format!("{what}'s pos"))?,
            None => Vector3::zeros(),
        };
        let rotation = match (attrs.get("quat"), attrs.get("euler")) {
            (Some(_), Some(_)) => {
                return Err(f.malformed(format!("{what} has both quat and euler")));
            }
            (Some(q), None) => f.quaternion(q, &format!("{what}'s quat"))?,
            (None, Some(e)) => {
                let mut e = f.vector(e, &format!("{what}'s euler"))?;
                if self.degrees {
                    e = e.map(f64::to_radians);
                }
                // MuJoCo's default sequence: about x, then the new y, then the new z.
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), e.x)
                    * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), e.y)
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), e.z)
            }
            (None, None) => UnitQuaternion::identity(),
        };
        Ok(pose(position, rotation))
    }

    /// The joints, geoms, sites and child bodies of `node`, the body `body`'s content.
    fn body_content(
        &mut self,
        node: roxmltree::Node,
        body: usize,
        class: &str,
    ) -> Result<(), SceneError> {
        let mut inertial = Inertial::ZERO;
        for child in node.children().filter(|c| c.is_element()) {
            match child.tag_name().name() {
                "geom" => {
                    let (geom, mass) = self.geom(child, body, class)?;
                    if mass > 0.0 {
                        let m = moments(&geom.shape, mass);
                        inertial = inertial.plus(&Inertial::principal(mass, &geom.pose, m));
                    }
                    self.scene.geoms.push(geom);
                }
                "joint" => {
                    if body == 0 {
                        return Err(self.file.malformed("a joint on the world body"));
                    }
                    let joint = self.joint(child, class)?;
                    self.scene.bodies[body].joints.push(joint);
                }
                "site" => {
                    let what = format!("site {:?}", child.attribute("name").unwrap_or(""));
                    let attrs = self.resolved(child, class, &SITE, &what)?;
                    let pose = self.frame(&attrs, &what)?;
                    self.scene.sites.push(Site {
                        name: attrs.get("name").cloned().unwrap_or_default(),
                        body,
                        pose,
                    });
                }
                "body" => {
                    let name = child.attribute("name").unwrap_or("").to_string();
                    let what = format!("body {name:?}");
                    let own = attributes(child);
                    if let Some(unknown) = own.keys().find(|k| !BODY.contains(&k.as_str())) {
                        return Err(self
                            .file
                            .unsupported(format!("{what}'s attribute {unknown:?}")));
                    }
                    let pose = self.frame(&own, &what)?;
                    let index = self.scene.bodies.len();
                    self.scene.bodies.push(Body {
                        name,
                        parent: Some(body),
                        pose,
                        joints: Vec::new(),
                        inertial: Inertial::ZERO,
                    });
                    let class = own
                        .get("childclass")
                        .map_or(class, String::as_str)
                        .to_string();
                    if class != "main" && !self.classes.contains_key(&class) {
                        return Err(self.file.malformed(format!(
                            "{what}'s childclass {class:?} is no default class"
                        )));
                    }
                    self.body_content(child, index, &class)?;
                }
                "camera" | "light" => {}
                other => return Err(self.file.unsupported(format!("<{other}>"))),
            }
        }
        if body != 0 {
            self.scene.bodies[body].inertial = inertial;
        }
        Ok(())
    }

    /// A geom and its mass.
    fn geom(
        &self,
        node: roxmltree::Node,
        body: usize,
        class: &str,
    ) -> Result<(Geom, f64), SceneError> {
        let f = self.file;
        let name = node.attribute("name").unwrap_or("").to_string();
        let what = format!("geom {name:?}");
        let attrs = self.resolved(node, class, &GEOM, &what)?;
        let size = match attrs.get("size") {
            Some(s) => f.numbers(s, None, &format!("{what}'s size"))?,
            None => Vec::new(),
        };
        let size_at = |i: usize| match size.get(i) {
            Some(&v) if v > 0.0 => Ok(v),
            Some(&v) => Err(f.malformed(format!("{what}'s size {i} is {v}, not positive"))),
            None => Err(f.malformed(format!("{what}'s size has no value {i}"))),
        };
        let mut pose = self.frame(&attrs, &what)?;
        let mut from_to_half = None;
        // MuJoCo turns the frame's z onto from - to (a capsule or cylinder is symmetric, but
        // the geom's frame is what a sound model or renderer reads).
        if let Some(ft) = attrs.get("fromto") {
            let v = f.numbers(ft, Some(6), &format!("{what}'s fromto"))?;
            let (a, b) = (
                Vector3::new(v[0], v[1], v[2]),
                Vector3::new(v[3], v[4], v[5]),
            );
            if (b - a).norm() < 1e-12 {
                return Err(f.malformed(format!("{what}'s fromto has both ends at one point")));
            }
            pose = crate::numbers::pose((a + b) / 2.0, z_onto(&(a - b)));
            from_to_half = Some((b - a).norm() / 2.0);
        }
        let kind = attrs.get("type").map_or("sphere", String::as_str);
        if from_to_half.is_some() && !matches!(kind, "capsule" | "cylinder") {
            return Err(f.unsupported(format!("{what}: fromto on a {kind}")));
        }
        let half_length = || from_to_half.map_or_else(|| size_at(1), Ok);
        let shape = match kind {
            "box" => Shape::Box {
                half: [size_at(0)?, size_at(1)?, size_at(2)?],
            },
            "sphere" => Shape::Sphere {
                radius: size_at(0)?,
            },
            "capsule" => Shape::Capsule {
                radius: size_at(0)?,
                half_length: half_length()?,
            },
            "cylinder" => Shape::Cylinder {
                radius: size_at(0)?,
                half_length: half_length()?,
            },
            "plane" => Shape::Plane,
            other => return Err(f.unsupported(format!("{what} of type {other:?}"))),
        };
        let d = ContactParams::DEFAULT;
        let list = |key: &str, default: &[f64]| -> Result<Vec<f64>, SceneError> {
            match attrs.get(key) {
                // MuJoCo fills what a short list leaves out from its defaults.
                Some(text) => {
                    let mut v = f.numbers(text, None, &format!("{what}'s {key}"))?;
                    if v.len() > default.len() {
                        return Err(f.malformed(format!("{what}'s {key} has too many numbers")));
                    }
                    v.extend_from_slice(&default[v.len()..]);
                    Ok(v)
                }
                None => Ok(default.to_vec()),
            }
        };
        let condim = self.bits(&attrs, "condim", u32::from(d.condim), &what)?;
        if ![1, 3, 4, 6].contains(&condim) {
            return Err(f.malformed(format!("{what}'s condim {condim} is not 1, 3, 4 or 6")));
        }
        let friction = list("friction", &d.friction)?;
        let solref = list("solref", &d.solref)?;
        let solimp = list("solimp", &d.solimp)?;
        let contact = ContactParams {
            contype: self.bits(&attrs, "contype", d.contype, &what)?,
            conaffinity: self.bits(&attrs, "conaffinity", d.conaffinity, &what)?,
            condim: condim as u8,
            friction: [friction[0], friction[1], friction[2]],
            solref: [solref[0], solref[1]],
            solimp: [solimp[0], solimp[1], solimp[2], solimp[3], solimp[4]],
        };
        let mass = match attrs.get("mass") {
            Some(_) => self.number(&attrs, "mass", 0.0, &what)?,
            None => self.number(&attrs, "density", 1000.0, &what)? * volume(&shape),
        };
        if mass < 0.0 {
            return Err(f.malformed(format!("{what}'s mass is negative")));
        }
        let mass = if matches!(shape, Shape::Plane) {
            0.0
        } else {
            mass
        };
        Ok((
            Geom {
                name,
                body,
                pose,
                shape,
                contact,
            },
            mass,
        ))
    }

    fn joint(&self, node: roxmltree::Node, class: &str) -> Result<Joint, SceneError> {
        let f = self.file;
        let name = node.attribute("name").unwrap_or("").to_string();
        let what = format!("joint {name:?}");
        let attrs = self.resolved(node, class, &JOINT, &what)?;
        let kind = match attrs.get("type").map_or("hinge", String::as_str) {
            "hinge" => JointKind::Hinge,
            "slide" => JointKind::Slide,
            "ball" => JointKind::Ball,
            other => return Err(f.unsupported(format!("{what} of type {other:?}"))),
        };
        let anchor = match attrs.get("pos") {
            Some(p) => f.vector(p, &format!("{what}'s pos"))?,
            None => Vector3::zeros(),
        };
        let axis = match attrs.get("axis") {
            Some(a) => f.vector(a, &format!("{what}'s axis"))?,
            None => Vector3::z(),
        };
        let axis = Unit::try_new(axis, 1e-12)
            .ok_or_else(|| f.malformed(format!("{what}'s axis is zero")))?;
        let range = match attrs.get("range") {
            Some(r) => {
                let r = f.numbers(r, Some(2), &format!("{what}'s range"))?;
                let scale = if self.degrees && kind == JointKind::Hinge {
                    std::f64::consts::PI / 180.0
                } else {
                    1.0
                };
                if r[0] >= r[1] {
                    return Err(f.malformed(format!("{what}'s range {r:?} is empty")));
                }
                Some([r[0] * scale, r[1] * scale])
            }
            None => None,
        };
        // MuJoCo's `autolimits`: a joint with a range is limited unless it says otherwise.
        let range = match attrs.get("limited").map(String::as_str) {
            None | Some("auto") | Some("true") => range,
            Some("false") => None,
            Some(other) => return Err(f.malformed(format!("{what}'s limited {other:?}"))),
        };
        if attrs.get("limited").map(String::as_str) == Some("true") && range.is_none() {
            return Err(f.malformed(format!("{what} is limited but has no range")));
        }
        if kind == JointKind::Ball && range.is_some() {
            return Err(f.unsupported(format!("{what}: a limited ball joint")));
        }
        Ok(Joint {
            name,
            kind,
            anchor,
            axis,
            range,
            stiffness: self.number(&attrs, "stiffness", 0.0, &what)?,
            damping: self.number(&attrs, "damping", 0.0, &what)?,
            armature: self.number(&attrs, "armature", 0.0, &what)?,
        })
    }
}
