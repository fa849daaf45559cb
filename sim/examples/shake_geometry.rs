//! How the tambourine's jingle pins lie over the shaking swing's elbow travel: their vertical
//! component (gravity's share along them) and the share of the swing's tangential acceleration
//! along them, for mounting the tambourine (assets/ur10_urdf/tools/tambourine.xml says how it
//! was mounted). A jingle clashes at a reversal only where a r |along| > g |vertical|.
//!
//!     cargo run --release -p aurl-sim --example shake_geometry [ASSETS_DIR]

use aurl_gym::Assets;
use aurl_gym::{JOINT_NAMES, TaskId};
use aurl_sim::scene;
use mujoco_rs::prelude::*;
use nalgebra::Vector3;

fn main() {
    let spec = TaskId::Shaking.spec();
    let assets = std::env::args()
        .nth(1)
        .map_or(Assets::Embedded, |d| Assets::Dir(d.into()));
    let model = scene::build(&spec, &assets, &Default::default()).expect("scene");
    let mut data = MjData::new(&model);
    let id = |kind, name: &str| model.name_to_id(kind, name).expect(name);
    let frame = id(MjtObjBase::mjOBJ_BODY, "tambourine_frame");
    let elbow_joint = id(MjtObjBase::mjOBJ_JOINT, JOINT_NAMES[2]);
    let elbow = model.jnt_qposadr()[elbow_joint] as usize;
    println!("travel  radius  pins vertical  swing along pins  (travel in rad, radius in m)");
    for k in 0..=6 {
        let travel = 0.05 * k as f64;
        for (j, &q) in spec.home.iter().enumerate() {
            let adr = model.jnt_qposadr()[id(MjtObjBase::mjOBJ_JOINT, JOINT_NAMES[j])] as usize;
            data.qpos_mut()[adr] = q;
        }
        data.qpos_mut()[elbow] = spec.home[2] + travel;
        data.forward();
        let axis = Vector3::from(data.xaxis()[elbow_joint]);
        let offset = Vector3::from(data.xpos()[frame]) - Vector3::from(data.xanchor()[elbow_joint]);
        let radial = offset - axis * axis.dot(&offset);
        let tangent = axis.cross(&radial).normalize();
        // The pins run along the frame's local x: the first column of its rotation matrix.
        let m = data.xmat()[frame];
        let pins = Vector3::new(m[0], m[3], m[6]);
        println!(
            "{travel:5.2}  {:6.3}  {:13.3}  {:16.3}",
            radial.norm(),
            pins[2],
            pins.dot(&tangent).abs()
        );
    }
}
