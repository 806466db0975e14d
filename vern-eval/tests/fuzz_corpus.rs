//! Every input the fuzz targets keep (their seed corpus in `fuzz/corpus/<target>` and every
//! input that once crashed one, in `fuzz/regressions/<target>`) replayed through the target's
//! body on stable Rust: none may panic, and every seed is accepted by its surface.

use std::path::{Path, PathBuf};

use vern_eval::fuzzing;

fn inputs(folder: &str, target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz")
        .join(folder)
        .join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut out: Vec<(PathBuf, Vec<u8>)> = entries
        .map(|e| {
            let p = e.unwrap().path();
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    out.sort();
    out
}

fn replay(target: &str, body: fn(&[u8]) -> bool) {
    let seeds = inputs("corpus", target);
    assert!(!seeds.is_empty(), "no seed corpus for {target}");
    for (path, bytes) in &seeds {
        // Seeds are named by what they are, and those not named `refused-*` must pass every
        // check; inputs the fuzzer added are named by their hash and may be refused.
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let must_pass = name.len() < 40 && !name.starts_with("refused-");
        let accepted = body(bytes);
        assert!(
            accepted || !must_pass,
            "seed {} was refused",
            path.display()
        );
    }
    for (_, bytes) in inputs("regressions", target) {
        body(&bytes);
    }
}

#[test]
fn classifier_folder_corpus_and_regressions_replay() {
    replay("classifier_folder", fuzzing::classifier_folder);
}

#[test]
fn cloud2_corpus_and_regressions_replay() {
    replay("cloud2", fuzzing::cloud2);
}

#[test]
fn laser_scan_corpus_and_regressions_replay() {
    replay("laser_scan", fuzzing::laser_scan);
}

#[test]
fn world_file_corpus_and_regressions_replay() {
    replay("world_file", fuzzing::world_file);
}

#[test]
fn camera_image_corpus_and_regressions_replay() {
    replay("camera_image", fuzzing::camera_image);
}

#[test]
fn controller_corpus_and_regressions_replay() {
    replay("controller", fuzzing::controller);
}
