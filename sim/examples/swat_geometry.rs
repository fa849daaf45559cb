//! Where the fly swatter is over the swing's shoulder travel, with the shaft straight: the
//! height above the swatting board's top and the distance along x of the flange, of the rigid
//! grip's end and of the blade's tip, for placing the board and the swatter's mount
//! (assets/ur10_urdf/cells/swatting.xml says how they were placed).
//!
//!     cargo run --release -p aurl-sim --example swat_geometry [ASSETS_DIR]

use aurl_gym::Assets;
use aurl_gym::{JOINT_NAMES, TaskId};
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
    let (centre, half) = (data.geom_xpos()[board], model.geom_size()[board]);
    let top = centre[2] + half[2];
    println!(
        "board top z = {top:.3} m, x from {:.3} to {:.3} m; per point its height above the top \
         and its x, m (travel in rad)",
        centre[0] - half[0],
        centre[0] + half[0]
    );
    println!("travel  flange (z, x)    grip end (z, x)   blade tip (z, x, y)");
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
            data.xpos()[flange],
            data.xpos()[grip],
            data.site_xpos()[tip],
        );
        println!(
            "{travel:5.1}  {:6.3} {:6.3}    {:6.3} {:6.3}    {:6.3} {:6.3} {:6.3}",
            f[2] - top,
            f[0],
            g[2] - top,
            g[0],
            t[2] - top,
            t[0],
            t[1]
        );
    }
}
