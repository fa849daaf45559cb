//! What `cargo xtask demo` builds and `cargo xtask test` tests, so that the second compiles
//! only the tests.
//!
//! Cargo compiles a crate once per feature set, and `cargo test` resolves features with the
//! dev-dependencies that `cargo build` leaves out: one that turns on a feature of a crate the
//! build also compiles (criterion's `either/use_std` did) makes the test build compile that
//! crate, and everything above it, again; below burn that is the GPU crates and burn itself.
//! `workspace-hack` turns such features on always; the test here finds any it lacks.

/// The whole workspace in the dev profile, with the GPU code path (wgpu) whose tests run on
/// lavapipe.
pub const SHARED_BUILD: [&str; 3] = ["--workspace", "--features", "aurl/wgpu"];

#[cfg(test)]
mod tests {
    use super::SHARED_BUILD;
    use std::collections::{BTreeMap, BTreeSet};
    use std::path::Path;
    use std::process::Command;

    /// Every package of the shared build and the feature sets cargo resolves for it (a build
    /// dependency can have another set than the same crate in the build), following `edges`.
    fn feature_sets(edges: &str) -> BTreeMap<String, BTreeSet<String>> {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let output = Command::new(cargo)
            .current_dir(root)
            .args([
                "tree",
                "--locked",
                "--prefix",
                "none",
                "--format",
                "{p} [{f}]",
            ])
            .args(SHARED_BUILD)
            .args(["--edges", edges])
            .output()
            .expect("cargo runs");
        assert!(
            output.status.success(),
            "cargo tree --edges {edges}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        let mut sets: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        // One tree per workspace member, apart by an empty line; each line
        // `name vX.Y.Z [(path)] [(proc-macro)] [f1,f2]`, with ` (*)` where seen before.
        let stdout = String::from_utf8(output.stdout).unwrap();
        for line in stdout.lines().filter(|l| !l.is_empty()) {
            let line = line.trim_end_matches(" (*)");
            let (package, features) = line
                .rsplit_once(" [")
                .unwrap_or_else(|| panic!("cargo tree's line {line:?}"));
            let mut words = package.split_whitespace();
            let name = format!("{} {}", words.next().unwrap(), words.next().unwrap());
            let features = features.trim_end_matches(']').to_string();
            sets.entry(name).or_default().insert(features);
        }
        sets
    }

    #[test]
    fn the_tests_dev_dependencies_change_no_feature_of_the_build() {
        let build = feature_sets("normal,build");
        let test = feature_sets("normal,build,dev");
        assert!(
            build.len() > 100,
            "cargo tree listed {} packages",
            build.len()
        );
        let changed: Vec<String> = build
            .iter()
            .filter_map(|(package, features)| {
                let other = &test[package];
                (other != features).then(|| format!("{package}: {features:?} -> {other:?}"))
            })
            .collect();
        assert!(
            changed.is_empty(),
            "the tests' dev-dependencies change these crates' features, so that `cargo xtask \
             test` would compile them and everything above them again; turn the features on in \
             workspace-hack/Cargo.toml:\n{}",
            changed.join("\n")
        );
    }
}
