//! Writes the seed inputs of the fuzz targets in `fuzz/` (one folder a target under
//! `fuzz/corpus/`), in the byte layouts `vern_eval::fuzzing` reads: a tiny classifier folder,
//! PointCloud2 buffers of both endiannesses with padding, three LaserScans, the repository's
//! world files, camera images of a few sizes, and the node controller's message sequences.

use std::path::{Path, PathBuf};

use clap::Parser;
use vern_classify::candle_core::{Device, Tensor};
use vern_classify::{
    Arch, EmbeddingConfig, EmbeddingNet, MobileNetConfig, ParamStore, ReferenceSet,
    VegetationClassifier,
};
use vern_core::VegetationClass;

/// Writes the fuzz targets' seed inputs.
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// The corpus folder (one folder a target is made in it).
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/corpus"))]
    out: PathBuf,
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join(name), bytes)
}

/// `[u32 length][classifier.json][classifier.safetensors]` of a classifier at width 0.1,
/// dimension 4 and 8 px input: every tensor of the real one, at a size a fuzzer can mutate.
fn tiny_classifier() -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let config = EmbeddingConfig {
        backbone: MobileNetConfig {
            arch: Arch::Small,
            width: 0.1,
            num_classes: None,
            bn_momentum: 0.1,
        },
        dim: 4,
        input_size: 8,
    };
    let ps = ParamStore::new(&Device::Cpu, 1);
    let net = EmbeddingNet::new(config, ps.var_builder())?;
    let eye: Vec<f32> = (0..16)
        .map(|i| if i % 5 == 0 { 1.0 } else { 0.0 })
        .collect();
    let refs = ReferenceSet::new(
        Tensor::from_vec(eye, (4, 4), &Device::Cpu)?,
        VegetationClass::ALL.to_vec(),
    )?;
    let c = VegetationClassifier::new(ps, net, refs, 2.0)?;
    let dir = std::env::temp_dir().join(format!("vern-fuzz-seed-{}", std::process::id()));
    c.save(&dir)?;
    let json = std::fs::read(dir.join("classifier.json"))?;
    let weights = std::fs::read(dir.join("classifier.safetensors"))?;
    std::fs::remove_dir_all(&dir)?;
    let mut out = (json.len() as u32).to_le_bytes().to_vec();
    out.extend(json);
    out.extend(weights);
    Ok(out)
}

fn cloud(step: u8, offsets: [u8; 3], big_endian: bool, points: &[[f32; 3]]) -> Vec<u8> {
    let mut out = vec![step, offsets[0], offsets[1], offsets[2], big_endian as u8];
    for p in points {
        let mut rec = vec![0xAB; step as usize];
        for (v, &o) in p.iter().zip(&offsets) {
            let b = if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            rec[o as usize..o as usize + 4].copy_from_slice(&b);
        }
        out.extend(rec);
    }
    out
}

fn scans() -> Vec<u8> {
    let mut out = Vec::new();
    for z in [0.3f32, 0.8, 1.6] {
        for v in [-1.5f32, 0.1, 0.1, 10.0, 0.0, 0.0, z] {
            out.extend(v.to_le_bytes());
        }
    }
    for k in 0..90 {
        let r = if k % 7 == 0 {
            f32::INFINITY
        } else {
            1.0 + (k % 30) as f32 * 0.1
        };
        out.extend(r.to_le_bytes());
    }
    out
}

fn image(width: u16, height: u16, tiles: (u8, u8)) -> Vec<u8> {
    let mut out = width.to_le_bytes().to_vec();
    out.extend(height.to_le_bytes());
    out.extend([tiles.0, tiles.1]);
    out.extend((0..768u32).map(|i| (i * 37 % 256) as u8));
    out
}

/// Records of `vern_eval::fuzzing::controller`.
mod controller {
    /// A cloud of 16 x 360 points 0.1 s on, in `base_link`: the ground 2 m around (`fill`
    /// 0), NaN (1), or none (`width` 0).
    pub fn cloud(width: u16, fill: u8) -> Vec<u8> {
        let mut r = vec![0, 10, 16];
        r.extend(width.to_le_bytes());
        r.extend([12, 0, 4, 8, 0, fill, 0, 0]);
        r
    }

    /// The same cloud in the frame `lidar`, which only TF places.
    pub fn cloud_in_lidar() -> Vec<u8> {
        let mut r = cloud(360, 0);
        *r.last_mut().unwrap_or(&mut 0) = 1;
        r
    }

    /// A transform of `parent` (0 map, 1 odom, 2 base_link, 3 lidar) to `child` at `at`,
    /// turned `yaw`.
    pub fn transform(parent: u8, child: u8, at: [f32; 3], yaw: f32, is_static: bool) -> Vec<u8> {
        let mut r = vec![8, 0, parent, child];
        for v in [at[0], at[1], at[2], yaw] {
            r.extend(v.to_le_bytes());
        }
        r.push(u8::from(is_static));
        r
    }

    pub fn odom(x: f32) -> Vec<u8> {
        let mut r = vec![3, 0];
        for v in [x, 0.0, 0.0, 0.0, 0.0] {
            r.extend(v.to_le_bytes());
        }
        r.push(0);
        r
    }

    pub fn goal(x: f32) -> Vec<u8> {
        let mut r = vec![4, 0];
        r.extend(x.to_le_bytes());
        r.extend(0f32.to_le_bytes());
        r.push(0);
        r
    }

    /// A goal `x` m along map's x axis.
    pub fn goal_in_map(x: f32) -> Vec<u8> {
        let mut r = goal(x);
        *r.last_mut().unwrap_or(&mut 0) = 2;
        r
    }

    pub fn camera_info(f: f32) -> Vec<u8> {
        let mut r = vec![2, 0];
        for v in [f, f, 80.0, 60.0] {
            r.extend(v.to_le_bytes());
        }
        r.extend(160u16.to_le_bytes());
        r.extend(120u16.to_le_bytes());
        r
    }

    pub const TICK: [u8; 2] = [10, 0];

    /// A path in odom through `points`.
    pub fn path(points: &[(f32, f32)]) -> Vec<u8> {
        let mut r = vec![9, 0, points.len() as u8, 0];
        for &(x, y) in points {
            r.extend(x.to_le_bytes());
            r.extend(y.to_le_bytes());
        }
        r
    }
    pub const CANCEL: [u8; 2] = [5, 0];

    pub fn stop(hold: bool) -> Vec<u8> {
        vec![6, 0, u8::from(hold)]
    }

    /// The ground seen, odometry and a cycle, `n` times.
    pub fn walk(n: usize) -> Vec<u8> {
        (0..n)
            .flat_map(|_| [cloud(360, 0), odom(0.0), TICK.to_vec()].concat())
            .collect()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let dir = |t: &str| args.out.join(t);
    write(&dir("classifier_folder"), "tiny", &tiny_classifier()?)?;
    let pts = [
        [1.0, 0.0, 0.3],
        [2.0, 1.0, 0.7],
        [f32::NAN, 0.0, 0.0],
        [0.5, -0.5, 1.6],
    ];
    write(
        &dir("cloud2"),
        "xyzi-le",
        &cloud(16, [0, 4, 8], false, &pts),
    )?;
    write(
        &dir("cloud2"),
        "xyz-be-padded",
        &cloud(20, [4, 8, 12], true, &pts),
    )?;
    write(&dir("cloud2"), "zyx", &cloud(12, [8, 4, 0], false, &pts))?;
    write(&dir("laser_scan"), "three", &scans())?;
    let worlds = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds");
    for e in std::fs::read_dir(&worlds)? {
        let p = e?.path();
        if let Some(name) = p.file_stem().and_then(|s| s.to_str()) {
            write(&dir("world_file"), name, &std::fs::read(&p)?)?;
        }
    }
    write(&dir("camera_image"), "64x48", &image(64, 48, (1, 1)))?;
    write(&dir("camera_image"), "192x144", &image(192, 144, (1, 2)))?;
    write(&dir("camera_image"), "refused-1x1", &image(1, 1, (0, 0)))?;
    use controller as k;
    let start = [k::odom(0.0), k::goal(5.0)].concat();
    write(
        &dir("controller"),
        "drive",
        &[start.clone(), k::walk(5)].concat(),
    )?;
    let blind = [
        k::cloud(0, 0),
        k::odom(0.0),
        k::TICK.to_vec(),
        k::cloud(360, 1),
    ]
    .concat();
    let blind = [
        start.clone(),
        k::walk(2),
        blind,
        k::TICK.to_vec(),
        k::walk(2),
    ]
    .concat();
    write(&dir("controller"), "drive-blind-drive", &blind)?;
    let hold = [k::stop(true), k::walk(2), k::stop(false), k::walk(2)].concat();
    let held = [start.clone(), hold, k::CANCEL.to_vec(), k::walk(1)].concat();
    write(&dir("controller"), "hold-release-cancel", &held)?;
    let infos = [
        k::camera_info(80.0),
        k::walk(1),
        k::camera_info(84.0),
        k::walk(1),
    ]
    .concat();
    write(&dir("controller"), "camera-infos", &[start, infos].concat())?;
    // A lidar that only TF places, a goal in map, and map -> odom moved a metre.
    let mut tf = [
        k::transform(2, 3, [0.0, 0.0, 0.0], 0.0, true),
        k::transform(0, 1, [1.0, 0.0, 0.0], 0.5, false),
        k::odom(0.0),
        k::goal_in_map(4.0),
    ]
    .concat();
    for _ in 0..3 {
        tf.extend([k::cloud_in_lidar(), k::odom(0.0), k::TICK.to_vec()].concat());
    }
    tf.extend(k::transform(0, 1, [2.0, 0.0, 0.0], 0.5, false));
    tf.extend([k::cloud_in_lidar(), k::odom(0.0), k::TICK.to_vec()].concat());
    write(&dir("controller"), "tf-lidar-map-goal", &tf)?;
    // A path round to the left, then a replan straight ahead.
    let path = [
        k::odom(0.0),
        k::path(&[(0.0, 0.0), (1.0, 1.0), (3.0, 1.0), (4.0, 0.0)]),
        k::walk(3),
        k::path(&[(0.0, 0.0), (4.0, 0.0)]),
        k::walk(2),
    ]
    .concat();
    write(&dir("controller"), "follow-path-replan", &path)?;
    let far = [k::odom(0.0), k::goal(1000.0), k::walk(3)].concat();
    write(&dir("controller"), "refused-far-goal", &far)?;
    Ok(())
}
