//! Every crate the workspace publishes ships the licence texts the workspace states
//! (`MIT OR Apache-2.0`), the same as the root's, so the next crate cannot miss them.

use std::path::Path;
use std::process::Command;

#[test]
fn every_published_crate_ships_both_licence_texts() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--locked"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let root = Path::new(meta["workspace_root"].as_str().unwrap());
    let mut published = Vec::new();
    for p in meta["packages"].as_array().unwrap() {
        // `publish = false` is an empty list of registries.
        if p["publish"].as_array().is_some_and(|r| r.is_empty()) {
            continue;
        }
        let name = p["name"].as_str().unwrap();
        assert_eq!(p["license"], "MIT OR Apache-2.0", "{name}");
        let dir = Path::new(p["manifest_path"].as_str().unwrap())
            .parent()
            .unwrap();
        for file in ["LICENSE-MIT", "LICENSE-APACHE"] {
            let text = std::fs::read(dir.join(file))
                .unwrap_or_else(|e| panic!("{name} ships no {file}: {e}"));
            assert_eq!(
                text,
                std::fs::read(root.join(file)).unwrap(),
                "{name}'s {file} is not the workspace's"
            );
        }
        published.push(name.to_owned());
    }
    // The control: the crates known to be published are among those checked.
    for name in ["vern-core", "vern-nav", "vern-ros2"] {
        assert!(published.iter().any(|p| p == name), "{published:?}");
    }
}
