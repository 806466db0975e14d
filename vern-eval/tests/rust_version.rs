//! The workspace's `rust-version` is no lower than what its locked dependencies declare, so a
//! user on the stated toolchain can build what the lock resolves to.

use std::process::Command;

/// `"1.87.0"` or `"1.89"` as (major, minor, patch).
fn version(s: &str) -> (u64, u64, u64) {
    let mut parts = s.split('.').map(|p| p.parse::<u64>().unwrap_or(0));
    (
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
        parts.next().unwrap_or(0),
    )
}

#[test]
fn rust_version_is_no_lower_than_any_locked_dependency_declares() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let host = Command::new("rustc")
        .arg("-vV")
        .output()
        .expect("rustc runs");
    let host = String::from_utf8_lossy(&host.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_owned))
        .expect("rustc -vV names the host");
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked"])
        .args(["--filter-platform", &host])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let members: Vec<&str> = meta["workspace_members"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m.as_str())
        .collect();
    // The packages the lock resolves to on this platform, with their features.
    let resolved: Vec<&str> = meta["resolve"]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| n["id"].as_str())
        .collect();
    let packages = meta["packages"].as_array().unwrap();
    let declared = |id: &str| {
        packages
            .iter()
            .find(|p| p["id"].as_str() == Some(id))
            .and_then(|p| p["rust_version"].as_str())
    };
    let ours: Vec<(u64, u64, u64)> = members
        .iter()
        .map(|m| version(declared(m).expect("every member states rust-version")))
        .collect();
    let ours = *ours.iter().min().unwrap();
    let mut needed = Vec::new();
    for id in resolved.iter().filter(|id| !members.contains(id)) {
        if let Some(v) = declared(id)
            && version(v) > ours
        {
            needed.push(format!("{id} needs {v}"));
        }
    }
    assert!(
        needed.is_empty(),
        "rust-version {ours:?} is below what the lock resolves to: {needed:?}"
    );
}
