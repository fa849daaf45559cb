//! The robot, tool and work-cell descriptions and the sound parameters under
//! `assets/ur10_urdf/`, embedded in the binary so that `aurl` runs from anywhere on its
//! defaults, or read from a directory a user edits. They are the tasks' data, read by every
//! engine (the MuJoCo backend compiles them, the sound model and the collision check read
//! them), so they live here, beside the tasks that name them.

use crate::task::{TaskId, Tool};
use std::path::PathBuf;

/// Where scene descriptions come from.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Assets {
    /// The files as they were when this binary was built.
    #[default]
    Embedded,
    /// A copy of `assets/ur10_urdf/` (same layout) to read at run time.
    Dir(PathBuf),
}

macro_rules! embedded {
    ($($path:literal),* $(,)?) => {
        &[$(($path, include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/ur10_urdf/", $path)))),*]
    };
}

const EMBEDDED: &[(&str, &str)] = embedded![
    "ur10.urdf",
    "tools/rattle.xml",
    "tools/tambourine.xml",
    "tools/fly_swatter.xml",
    "tools/rope_ball.xml",
    "cells/rattling.xml",
    "cells/shaking.xml",
    "cells/swatting.xml",
    "cells/striking-horizontal.xml",
    "cells/striking-vertical.xml",
    "sound/materials.toml",
    "sound/sensor.toml",
    "sound/rattling.toml",
    "sound/shaking.toml",
    "sound/swatting.toml",
    "sound/striking-horizontal.toml",
    "sound/striking-vertical.toml",
];

impl Assets {
    /// Where `relative` is read from: the path itself for an embedded file, else the file's
    /// path in the directory. What an error about the file names.
    pub fn path_of(&self, relative: &str) -> PathBuf {
        match self {
            Assets::Embedded => relative.into(),
            Assets::Dir(dir) => dir.join(relative),
        }
    }

    /// The text of `relative` (e.g. `tools/rattle.xml`); the error does not repeat the path,
    /// which the reader names ([`Assets::path_of`]).
    pub fn read_text(&self, relative: &str) -> std::io::Result<String> {
        match self {
            Assets::Embedded => EMBEDDED
                .iter()
                .find(|(p, _)| *p == relative)
                .map(|(_, text)| text.to_string())
                .ok_or_else(|| {
                    std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "not among the embedded assets",
                    )
                }),
            Assets::Dir(dir) => std::fs::read_to_string(dir.join(relative)),
        }
    }

    pub fn robot_path() -> &'static str {
        crate::task::ROBOT_FILE
    }

    pub fn tool_path(tool: Tool) -> String {
        tool.file()
    }

    pub fn cell_path(task: TaskId) -> String {
        task.cell_file()
    }

    /// The files a task's scene is made of: the robot, its tool, its cell.
    pub fn scene_paths(task: &crate::TaskSpec) -> [String; 3] {
        [
            Self::robot_path().to_string(),
            Self::tool_path(task.tool),
            Self::cell_path(task.id),
        ]
    }

    /// Where the assets come from, as a dataset's description records it.
    pub fn label(&self) -> String {
        match self {
            Assets::Embedded => "embedded".to_string(),
            Assets::Dir(d) => d.display().to_string(),
        }
    }

    /// The task's sound parameters (with `sound/sensor.toml` and `sound/materials.toml`).
    pub fn sound_path(task: TaskId) -> String {
        task.sound_file()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;
    use std::path::Path;
    use strum::VariantArray;

    /// Every file under `dir`, by its path relative to `root` with `/` between the parts.
    fn files_under(root: &Path, dir: &Path, found: &mut BTreeSet<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                files_under(root, &path, found);
            } else {
                let relative = path.strip_prefix(root).unwrap();
                let parts: Vec<_> = relative.iter().map(|p| p.to_str().unwrap()).collect();
                found.insert(parts.join("/"));
            }
        }
    }

    /// The binary embeds exactly what `assets/ur10_urdf/` holds, and every task finds its
    /// cell, tool and sound among it: a file, task or tool added to one side only fails here
    /// rather than at a user's run ("not among the embedded assets").
    #[test]
    fn the_embedded_files_are_the_asset_directory_and_hold_every_task_s_own() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ur10_urdf");
        let mut on_disk = BTreeSet::new();
        files_under(&root, &root, &mut on_disk);
        let embedded: BTreeSet<String> = EMBEDDED.iter().map(|(p, _)| p.to_string()).collect();
        assert_eq!(embedded, on_disk);
        for task in TaskId::ALL {
            let own = [
                Assets::cell_path(task),
                Assets::sound_path(task),
                Assets::tool_path(task.spec().tool),
            ];
            for path in own {
                assert!(embedded.contains(&path), "{task}: {path} is not embedded");
                assert!(Assets::Embedded.read_text(&path).is_ok(), "{task}: {path}");
            }
        }
        let tools: BTreeSet<String> = Tool::VARIANTS
            .iter()
            .map(|&t| Assets::tool_path(t))
            .collect();
        let tool_files: BTreeSet<String> = embedded
            .iter()
            .filter(|p| p.starts_with("tools/"))
            .cloned()
            .collect();
        assert_eq!(tools, tool_files, "the tools and their files");
        for tool in Tool::VARIANTS {
            assert!(
                TaskId::ALL.iter().any(|t| t.spec().tool == *tool),
                "no task uses {tool:?}"
            );
        }
    }
}
