//! The installed command end to end: a tiny classifier trained from a folder of JPEGs
//! through the `vern-classify` binary, then calibrated, given new references, reported on
//! and run on an image, each output read back.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use image::{Rgb, RgbImage};

const CLASSES: [&str; 4] = ["sparse_grass", "dense_grass", "bush", "tree"];

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vern-classify"));
    c.env("RAYON_NUM_THREADS", "2");
    c
}

fn run(args: &[&str]) -> Output {
    let out = bin().args(args).output().expect("the binary starts");
    assert!(
        out.status.success(),
        "vern-classify {}: {}\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `n` JPEGs a class, each class its own colour and stripe pitch, with a seeded jitter.
fn write_photos(root: &Path, n: usize, seed: u32) {
    for (k, class) in CLASSES.iter().enumerate() {
        let dir = root.join(class);
        std::fs::create_dir_all(&dir).unwrap();
        for i in 0..n {
            let mut state = seed.wrapping_mul(7919) ^ (k as u32 * 131 + i as u32 * 17 + 1);
            let mut noise = move || {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                (state % 40) as u8
            };
            let base = [[150u8, 200, 90], [40, 110, 30], [90, 70, 30], [60, 40, 20]][k];
            let pitch = 2 + 3 * k as u32;
            let img = RgbImage::from_fn(48, 40, |u, v| {
                let stripe = if (u / pitch + v / (pitch + 1)).is_multiple_of(2) {
                    30
                } else {
                    0
                };
                let n = noise();
                Rgb(base.map(|c| c.saturating_add(stripe).saturating_add(n)))
            });
            img.save(dir.join(format!("{class}_{i}.jpg"))).unwrap();
        }
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vern-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(str::to_owned)
        .collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn unit(v: &serde_json::Value) -> f64 {
    let x = v.as_f64().unwrap_or_else(|| panic!("{v} is no number"));
    assert!((0.0..=1.0).contains(&x), "{x}");
    x
}

#[test]
fn a_tiny_classifier_trains_from_jpegs_and_every_subcommand_reads_it() {
    let root = scratch("e2e");
    let (train, held, refs) = (root.join("train"), root.join("held"), root.join("refs"));
    write_photos(&train, 10, 1);
    write_photos(&held, 6, 2);
    write_photos(&refs, 3, 3);
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let weights = root.join("weights");
    let tiny = [
        "--size",
        "32",
        "--width",
        "0.25",
        "--dim",
        "8",
        "--epochs",
        "2",
        "--steps",
        "2",
        "--pairs",
        "2",
        "--refs",
        "2",
        "--val",
        "0.3",
        "--augment",
        "flip",
    ];
    let mut args = vec!["train", "--data"];
    let (t, h, w) = (s(&train), s(&held), s(&weights));
    args.extend([t.as_str(), "--eval", h.as_str(), "--out", w.as_str()]);
    args.extend(tiny);
    let out = run(&args);
    assert!(String::from_utf8_lossy(&out.stdout).contains("classifier written to"));
    for f in [
        "classifier.safetensors",
        "classifier.json",
        "reliability.png",
        "tiles.png",
    ] {
        assert!(weights.join(f).is_file(), "{f}");
    }
    let history = lines(&weights.join("history.csv"));
    assert_eq!(
        history[0],
        "epoch,train_loss,val_loss,accuracy,macro_f1,lr,seconds"
    );
    assert_eq!(history.len(), 3, "a line an epoch: {history:?}");
    assert!(history[1].starts_with("1,") && history[2].starts_with("2,"));
    let predictions = lines(&weights.join("predictions.csv"));
    assert_eq!(predictions.len(), 1 + 4 * 6, "a line a held-out image");
    assert!(
        predictions
            .iter()
            .skip(1)
            .all(|l| l.split(',').count() == 6)
    );
    let rep = json(&weights.join("report.json"));
    assert_eq!(rep["epochs"], 2);
    assert_eq!(rep["held_out"]["images"], 24);
    unit(&rep["held_out"]["accuracy"]);
    unit(&rep["held_out"]["macro_f1"]);
    let meta = json(&weights.join("classifier.json"));
    assert!(
        meta["calibration"].is_object(),
        "calibrated on the validation split"
    );
    assert_eq!(meta["reference_files"].as_array().unwrap().len(), 8);

    // report: the same classifier on the held-out folder.
    let report_dir = root.join("report");
    let r = s(&report_dir);
    run(&["report", "--weights", &w, "--data", &h, "--out", &r]);
    let rep = json(&report_dir.join("report.json"));
    assert_eq!(rep["images"], 24);
    assert_eq!(rep["calibrated"], true);
    let confusion: u64 = rep["confusion"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|v| v.as_u64().unwrap()))
        .sum();
    assert_eq!(confusion, 24);
    assert_eq!(lines(&report_dir.join("predictions.csv")).len(), 25);

    // refs: new references (three a class), recalibrated on the training folder.
    let swapped = root.join("swapped");
    let (rf, sw) = (s(&refs), s(&swapped));
    run(&[
        "refs",
        "--weights",
        &w,
        "--refs",
        &rf,
        "--data",
        &t,
        "--eval",
        &h,
        "--out",
        &sw,
        "--tiles-per-bin",
        "8",
    ]);
    let meta = json(&swapped.join("classifier.json"));
    let files = meta["reference_files"].as_array().unwrap();
    assert_eq!(files.len(), 12);
    assert!(files.iter().all(|f| f.as_str().unwrap().ends_with(".jpg")));
    assert!(meta["calibration"].is_object());
    let before = std::fs::read(weights.join("classifier.safetensors")).unwrap();
    let after = std::fs::read(swapped.join("classifier.safetensors")).unwrap();
    assert_ne!(before, after, "the references are stored with the weights");
    let rep = json(&swapped.join("report.json"));
    assert_eq!(rep["references"]["bush"], 3);
    unit(&rep["calibrated"]["ece"]);

    // refs --keep: one class's images added beside the swapped classifier's twelve.
    let some = root.join("some");
    std::fs::create_dir_all(some.join("dense_grass")).unwrap();
    for e in std::fs::read_dir(refs.join("dense_grass")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, some.join("dense_grass").join(p.file_name().unwrap())).unwrap();
    }
    let kept = root.join("kept");
    run(&[
        "refs",
        "--weights",
        &sw,
        "--refs",
        &s(&some),
        "--keep",
        "--out",
        &s(&kept),
    ]);
    let meta = json(&kept.join("classifier.json"));
    let files = meta["reference_files"].as_array().unwrap();
    assert_eq!(files.len(), 15);
    let rep = json(&kept.join("report.json"));
    assert_eq!(rep["kept_own"], true);
    assert_eq!(rep["references"]["dense_grass"], 3);
    assert_eq!(rep["references"]["bush"], 0);
    // Without --keep the same folder lacks classes and is refused.
    let out = bin()
        .args([
            "refs",
            "--weights",
            &sw,
            "--refs",
            &s(&some),
            "--out",
            &s(&kept),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());

    // calibrate: the swapped classifier on the held-out folder.
    let calibrated = root.join("calibrated");
    let c = s(&calibrated);
    let out = run(&[
        "calibrate",
        "--weights",
        &sw,
        "--data",
        &h,
        "--out",
        &c,
        "--tiles-per-bin",
        "8",
    ]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("expected calibration error"));
    assert!(calibrated.join("classifier.json").is_file());

    // classify: a photo cut into 2 x 3 tiles, a JSON line each.
    let photo = held.join("bush").join("bush_0.jpg");
    let drawn = root.join("drawn.png");
    let (p, d) = (s(&photo), s(&drawn));
    let out = run(&[
        "classify",
        "--weights",
        &c,
        "--image",
        &p,
        "--out",
        &d,
        "--grid",
        "2x3",
    ]);
    let tiles: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(tiles.len(), 6);
    for (i, t) in tiles.iter().enumerate() {
        assert_eq!(t["tile"], i);
        assert!(CLASSES.contains(&t["class"].as_str().unwrap()));
        unit(&t["kappa"]);
    }
    let img = image::open(&drawn).unwrap();
    assert_eq!((img.width(), img.height()), (48, 40));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn help_lists_every_subcommand_and_bad_input_is_refused_by_name() {
    let out = run(&["--help"]);
    let help = String::from_utf8(out.stdout).unwrap();
    for sub in ["train", "calibrate", "refs", "report", "classify"] {
        assert!(help.contains(sub), "{sub} in {help}");
        let out = run(&[sub, "--help"]);
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(
            text.contains("--device") && text.contains("--threads"),
            "{text}"
        );
    }
    // Bad usage: clap's exit code 2, naming the flag.
    let out = bin()
        .args(["train", "--data", "d", "--lr", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lr"));
    // A folder that is not there: exit code 1 and a sentence naming it.
    let root = scratch("missing");
    let missing = root.join("no-such-folder");
    let out = bin()
        .args([
            "report",
            "--weights",
            missing.to_str().unwrap(),
            "--data",
            "x",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("error: ") && err.contains("no-such-folder"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&root);
}
