//! The pre-flight collision check against the project's own robot, tool and cell files: the
//! paper's motions from home pass, a motion into the cell is refused with what would hit what.

use aurl_gym::robot::UR10_CB3;
use aurl_gym::ur::follow;
use aurl_gym::ur::program;
use aurl_gym::{TaskId, TaskSpec, trajectory};
use aurl_real::collision::CellCollision;
use rand::SeedableRng;

mod common;
use common::asset;

fn model(spec: &TaskSpec, margin: f64) -> CellCollision {
    common::collision_model(spec, margin)
}

fn path(spec: &TaskSpec, motions: Vec<aurl_gym::ur::Motion>) -> Vec<(f64, [f64; 6])> {
    follow(&UR10_CB3, motions, &spec.home)
        .unwrap()
        .samples
        .iter()
        .map(|s| (s.t, s.q))
        .collect()
}

/// 100 random actions of every task, and its reset, keep 2 cm from the cell.
#[test]
fn the_paper_s_motions_clear_the_cell() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for task in TaskId::ALL {
        let spec = task.spec();
        let cell = model(&spec, 0.02);
        let mut least: Option<aurl_real::collision::Clearance> = None;
        for _ in 0..100 {
            let action = spec.sample_action(&mut rng);
            let t = trajectory(&spec, &action).unwrap();
            match cell.check_path(path(&spec, program(&t))) {
                Ok(c) if least.as_ref().is_none_or(|l| c.distance_m < l.distance_m) => {
                    least = Some(c)
                }
                Ok(_) => {}
                Err(e) => panic!("{task} {action:?}: {e}"),
            }
        }
        let reset: Vec<_> = spec
            .reset_moves
            .iter()
            .map(|m| aurl_gym::ur::Motion::Movej(*m))
            .collect();
        // The reset starts wherever the last episode left the arm: from home here.
        cell.check_path(path(&spec, reset))
            .unwrap_or_else(|e| panic!("{task} reset: {e}"));
        let least = least.unwrap();
        println!("{task}: the closest any of 100 random motions comes to the cell: {least}");
        assert!(least.distance_m.is_finite() && least.distance_m > 0.02);
    }
}

/// The shoulder driven down at 2 rad/s for long, the elbow folded as swatting holds it: the
/// forearm's wrist comes down onto the robot's own stand, and the check says what, and when.
#[test]
fn a_motion_into_the_cell_is_refused_naming_what_hits_what() {
    let spec = TaskId::Swatting.spec();
    let cell = model(&spec, 0.02);
    let qd = [0.0, 2.0, 0.0, 0.0, 0.0, 0.0];
    let motions = vec![
        aurl_gym::ur::Motion::Speedj { qd, acc: 4.0 },
        aurl_gym::ur::Motion::Speedj { qd, acc: 4.0 },
        aurl_gym::ur::Motion::Speedj {
            qd: [0.0; 6],
            acc: 0.5,
        },
    ];
    let err = cell.check_path(path(&spec, motions)).unwrap_err();
    println!("{err}");
    assert!(err.t > 0.1, "{err}");
    assert_eq!(
        (err.moving.as_str(), err.cell.as_str()),
        ("wrist_1_link#0", "stand"),
        "{err}"
    );
    assert!(err.distance_m < 0.02);
}

/// A description the check cannot read fully is an error that says what, never a shape left out.
#[test]
fn descriptions_it_cannot_read_are_errors_that_say_what() {
    let bad_geom = asset("cells/rattling.xml").replace("type=\"box\"", "type=\"mesh\"");
    let err = CellCollision::load(
        &asset("ur10.urdf"),
        &asset("tools/rattle.xml"),
        &bad_geom,
        ["a", "b", "c"],
        0.02,
    )
    .unwrap_err();
    assert!(err.to_string().contains("mesh"), "{err}");
    let no_mount = asset("cells/rattling.xml").replace("ur10_mount", "elsewhere");
    let err = CellCollision::load(
        &asset("ur10.urdf"),
        &asset("tools/rattle.xml"),
        &no_mount,
        ["a", "b", "c"],
        0.02,
    )
    .unwrap_err();
    assert!(err.to_string().contains("ur10_mount"), "{err}");
    // Row by row: what the check refuses to guess, and the words it says it in.
    let cell = asset("cells/swatting.xml");
    let rows = [
        (
            cell.replace("type=\"box\"", "class=\"nowhere\" type=\"box\""),
            "class",
        ),
        (
            cell.replace(
                "<compiler angle=\"radian\"/>",
                "<compiler angle=\"radian\" eulerseq=\"zyx\"/>",
            ),
            "eulerseq",
        ),
        (
            cell.replace("<worldbody>", "<include file=\"more.xml\"/><worldbody>"),
            "include",
        ),
        (
            cell.replace(
                "pos=\"-0.90 -0.135 -0.241\"",
                "pos=\"-0.90 -0.135 -0.241\" quat=\"0 0 0 0\"",
            ),
            "quat is zero",
        ),
        (
            cell.replace("size=\"0.225 0.30 0.006\"", "size=\"0.225 -0.30 0.006\""),
            "not positive",
        ),
    ];
    for (text, why) in rows {
        let err = CellCollision::load(
            &asset("ur10.urdf"),
            &asset("tools/fly_swatter.xml"),
            &text,
            ["a", "b", "c"],
            0.02,
        )
        .map(|_| ())
        .expect_err(why);
        assert!(err.to_string().contains(why), "{why}: {err}");
    }
    let urdf = asset("ur10.urdf").replace(
        "<cylinder radius=\"0.054\" length=\"0.48\"/>",
        "<cylinder radius=\"0.054\"/>",
    );
    let err = CellCollision::load(
        &urdf,
        &asset("tools/fly_swatter.xml"),
        &cell,
        ["a", "b", "c"],
        0.02,
    )
    .unwrap_err();
    assert!(err.to_string().contains("has no length"), "{err}");
}

/// MuJoCo's default angle unit is the degree: a cell that says nothing is read in degrees, and
/// lands where the same cell in radians does.
#[test]
fn euler_angles_are_read_in_the_compiler_s_unit() {
    let spec = TaskId::Swatting.spec();
    let radians = asset("cells/swatting.xml").replace(
        "<body name=\"swat_board\" pos=\"-0.90 -0.135 -0.241\">",
        "<body name=\"swat_board\" pos=\"-0.90 -0.135 -0.241\" euler=\"0 0 0.5\">",
    );
    let degrees = radians.replace("<compiler angle=\"radian\"/>", "").replace(
        "euler=\"0 0 0.5\"",
        &format!("euler=\"0 0 {}\"", 0.5f64.to_degrees()),
    );
    let load = |cell: &str| {
        CellCollision::load(
            &asset("ur10.urdf"),
            &asset("tools/fly_swatter.xml"),
            cell,
            ["a", "b", "c"],
            0.02,
        )
        .unwrap()
    };
    let t = trajectory(&spec, &spec.action_space.center()).unwrap();
    let a = load(&radians).check_path(path(&spec, program(&t))).unwrap();
    let b = load(&degrees).check_path(path(&spec, program(&t))).unwrap();
    assert!(
        (a.distance_m - b.distance_m).abs() < 1e-6,
        "{a} against {b}"
    );
}
