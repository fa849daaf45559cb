//! Where the fly swatter is over the swing's shoulder travel, with the shaft straight: the
//! heights of the flange, the grip's end and the blade's tip above the swatting board, for
//! placing the board (assets/ur10_urdf/cells/swatting.xml says how it was placed).
//!
//!     cargo run --release -p aurl-sim --example swat_geometry [ASSETS_DIR]

use aurl_gym::{JOINT_NAMES, TaskId};
use aurl_sim::assets::Assets;
use aurl_sim::scene;
use mujoco_rs::prelude::*;

fn main() {
    let spec = TaskId::Swatting.spec();
    let assets = std::env::args()
        .nth(1)
        .map_or(Assets::Embedded, |d| Assets::Dir(d.into()));
    let model = scene::build(&spec, &assets, &Default::default()).expect("scene");
    let mut data = MjData::new(&model);
    let id = |kind, name: &str| model.name_to_id(kind, name).expect(name);
    let board = id(MjtObjBase::mjOBJ_GEOM, "swat_board");
    let tip = id(MjtObjBase::mjOBJ_SITE, "swatter_tip");
    let grip = id(MjtObjBase::mjOBJ_BODY, "swatter_shaft0");
    let flange = id(MjtObjBase::mjOBJ_BODY, "swatter");
    let shoulder = model.jnt_qposadr()[id(MjtObjBase::mjOBJ_JOINT, JOINT_NAMES[1])] as usize;
    data.forward();
    let top = data.geom_xpos()[board][2] + model.geom_size()[board][2];
    println!("board top z = {top:.3} m; heights above it, m (travel in rad):");
    println!("travel  flange  grip_end  blade_tip  tip_x  tip_y");
    for k in 0..=12 {
        let travel = 0.1 * k as f64;
        for (j, &q) in spec.home.iter().enumerate() {
            let adr = model.jnt_qposadr()[id(MjtObjBase::mjOBJ_JOINT, JOINT_NAMES[j])] as usize;
            data.qpos_mut()[adr] = q;
        }
        // The swing turns the shoulder by +travel (the primitive's positive shoulder speed).
        data.qpos_mut()[shoulder] = spec.home[1] + travel;
        data.forward();
        let (f, g, t) = (
            data.xpos()[flange][2] - top,
            data.xpos()[grip][2] - top,
            data.site_xpos()[tip],
        );
        println!(
            "{travel:5.1}  {f:6.3}  {g:8.3}  {:9.3}  {:5.2}  {:5.2}",
            t[2] - top,
            t[0],
            t[1]
        );
    }
}
