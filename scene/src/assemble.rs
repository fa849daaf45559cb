//! A task's scene: the robot at the cell's `ur10_mount`, the tool at the robot's `tool0`, as
//! the MuJoCo backend attaches them, with the same collision classes.

use crate::{Scene, SceneError, mjcf, urdf};
use aurl_gym::{Assets, TaskSpec};

/// The arm's bodies. The UR's controller compensates their weight (the payload's it does not:
/// the servos carry the tool), so every engine takes gravity off these bodies alone.
pub const ARM_BODIES: [&str; 7] = [
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
    "tool0",
];

/// The text of the asset `relative`, or an error that names its file.
pub fn read(assets: &Assets, relative: &str) -> Result<String, SceneError> {
    assets
        .read_text(relative)
        .map_err(|error| SceneError::Read {
            path: assets.path_of(relative),
            error,
        })
}

/// The scene of `task` from `assets`.
///
/// URDF has no collision filtering, so the arm's collision shapes are given the tools'
/// convention: they touch the work cell (class 1) and nothing else.
pub fn assemble(task: &TaskSpec, assets: &Assets) -> Result<Scene, SceneError> {
    let read = |relative: &str| read(assets, relative);
    let cell_path = Assets::cell_path(task.id);
    let tool_path = Assets::tool_path(task.tool);
    let mut cell = mjcf::parse(&read(&cell_path)?, &cell_path)?;
    let mut robot = urdf::parse(&read(Assets::robot_path())?, Assets::robot_path())?;
    let tool = mjcf::parse(&read(&tool_path)?, &tool_path)?;
    for geom in &mut robot.geoms {
        if !geom.contact.is_visual() {
            geom.contact.contype = 0;
            geom.contact.conaffinity = 1;
        }
    }
    let flange = robot.body("tool0").ok_or_else(|| SceneError::Malformed {
        file: Assets::robot_path().into(),
        what: "there is no link tool0".into(),
    })?;
    robot.graft(flange, tool);
    let mount = cell
        .body("ur10_mount")
        .ok_or_else(|| SceneError::Malformed {
            file: cell_path.clone(),
            what: "there is no body ur10_mount".into(),
        })?;
    cell.graft(mount, robot);
    Ok(cell)
}

impl Scene {
    /// Puts `other` into this scene at `at`: its world body's content goes on `at`, its bodies
    /// become `at`'s descendants, after `at`'s own children (as MuJoCo's attach does).
    pub fn graft(&mut self, at: usize, other: Scene) {
        let base = self.bodies.len() - 1;
        let map = |b: usize| if b == 0 { at } else { base + b };
        for mut body in other.bodies.into_iter().skip(1) {
            body.parent = body.parent.map(map);
            self.bodies.push(body);
        }
        self.geoms.extend(other.geoms.into_iter().map(|mut g| {
            g.body = map(g.body);
            g
        }));
        self.sites.extend(other.sites.into_iter().map(|mut s| {
            s.body = map(s.body);
            s
        }));
        self.renumber_depth_first();
    }

    /// Numbers the bodies depth first, children in the order they were added, and orders the
    /// geoms and sites by body, as MuJoCo's compiler does.
    fn renumber_depth_first(&mut self) {
        let n = self.bodies.len();
        let mut children = vec![Vec::new(); n];
        for (b, body) in self.bodies.iter().enumerate() {
            if let Some(p) = body.parent {
                children[p].push(b);
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut stack = vec![0];
        while let Some(b) = stack.pop() {
            order.push(b);
            stack.extend(children[b].iter().rev());
        }
        let mut new_index = vec![0; n];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new;
        }
        let mut old: Vec<Option<crate::Body>> = std::mem::take(&mut self.bodies)
            .into_iter()
            .map(Some)
            .collect();
        self.bodies = order
            .iter()
            .map(|&b| {
                let mut body = old[b].take().expect("each body once");
                body.parent = body.parent.map(|p| new_index[p]);
                body
            })
            .collect();
        for g in &mut self.geoms {
            g.body = new_index[g.body];
        }
        self.geoms.sort_by_key(|g| g.body);
        for s in &mut self.sites {
            s.body = new_index[s.body];
        }
        self.sites.sort_by_key(|s| s.body);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aurl_gym::TaskId;

    /// Every task assembles from the embedded files, its tool on the flange and its microphones
    /// among the sites; parents come before children.
    #[test]
    fn every_task_assembles_with_its_tool_on_the_flange_and_its_microphones() {
        for id in TaskId::ALL {
            let spec = id.spec();
            let scene = assemble(&spec, &Assets::Embedded).unwrap();
            for (b, body) in scene.bodies.iter().enumerate().skip(1) {
                assert!(body.parent.unwrap() < b, "{id}: body {b} before its parent");
            }
            for mic in &spec.microphones {
                assert!(
                    scene.sites.iter().any(|s| &s.name == mic),
                    "{id}: no site {mic}"
                );
            }
            let flange = scene.body("tool0").unwrap();
            let tool_root = scene
                .bodies
                .iter()
                .position(|b| b.parent == Some(flange))
                .unwrap();
            assert!(
                scene.bodies[tool_root].joints.is_empty(),
                "{id}: the tool is not welded to the flange"
            );
            let arm = scene.body("shoulder_link").unwrap();
            assert!(
                scene
                    .geoms
                    .iter()
                    .filter(|g| g.body == arm && !g.contact.is_visual())
                    .all(|g| g.contact.contype == 0 && g.contact.conaffinity == 1)
            );
        }
    }

    /// A file with an attribute that would change the physics is refused by name.
    #[test]
    fn an_attribute_the_reader_does_not_take_is_an_error_naming_it() {
        let text = r#"<mujoco><worldbody><body name="b"><geom size="0.1" margin="0.01"/></body></worldbody></mujoco>"#;
        let error = mjcf::parse(text, "cell.xml").unwrap_err().to_string();
        assert!(
            error.contains("cell.xml") && error.contains("margin"),
            "{error}"
        );
        let text = r#"<mujoco><worldbody><body><freejoint/></body></worldbody></mujoco>"#;
        let error = mjcf::parse(text, "cell.xml").unwrap_err().to_string();
        assert!(error.contains("freejoint"), "{error}");
        let text = r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="a.stl"/></geometry></collision></link></robot>"#;
        let error = urdf::parse(text, "r.urdf").unwrap_err().to_string();
        assert!(
            error.contains("mesh") && error.contains("r.urdf"),
            "{error}"
        );
    }

    /// A missing asset directory's file is an error that names its path.
    #[test]
    fn a_missing_file_is_named() {
        let assets = Assets::Dir("/nonexistent/aurl-assets".into());
        let error = assemble(&TaskId::Shaking.spec(), &assets)
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("/nonexistent/aurl-assets/cells/shaking.xml"),
            "{error}"
        );
    }
}
