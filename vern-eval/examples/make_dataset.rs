//! Writes a labelled training set of the four vegetation classes, rendered by the simulator:
//! `DIR/sparse_grass/*.png`, `DIR/dense_grass`, `DIR/bush`, `DIR/tree`, the folder-per-class
//! layout the classifier trains from.
//!
//! Each tile is a quadrant of a camera image aimed at an object of its class from a random
//! viewpoint in a random scenario world, under random light. Its colours overlap the other
//! classes' (dry and green grass, sunlit and shaded bushes, mossy bark, canopies against
//! grass), and it is often partly occluded or mixed, so only texture and shape separate the
//! classes.
//!
//! ```text
//! cargo run --release --example make_dataset -- --out DIR [--per-class N] [--tile-width W]
//!     [--seed S] [--min-purity P] [--min-purity-npv P] [--robot-views F]
//! ```
//!
//! - `--out DIR`: where to write (default `out/dataset`);
//! - `--per-class N`: tiles of each class (default 300);
//! - `--tile-width W`: tile width in pixels; tiles are 4:3, like the camera's quadrants
//!   (default 96, so 96 x 72);
//! - `--seed S`: the seed of worlds, viewpoints and light (default 0): the same seed writes
//!   the same files;
//! - `--min-purity P`: the smallest share of a grass tile its class must cover (default 0.45);
//! - `--min-purity-npv P`: the same for bush and tree tiles (default 0.45; 0.2 is the share
//!   at which the evaluation counts a tile as non-pliable);
//! - `--robot-views F`: the share of views from the robot's own camera mount on the way from
//!   a scenario's start to its goal, as the navigator sees them (default 0; the committed
//!   classifier was trained with 0.5).

use std::path::PathBuf;

use vern_eval::progress::ProgressBar;
use vern_sim::dataset::{DatasetConfig, DatasetGenerator};

const USAGE: &str = "usage: make_dataset --out DIR [--per-class N] [--tile-width W] [--seed S] [--min-purity P] [--min-purity-npv P] [--robot-views F]";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut out = PathBuf::from("out/dataset");
    let mut per_class = 300usize;
    let mut config = DatasetConfig::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().ok_or(format!("{name} needs a value\n{USAGE}"));
        match a.as_str() {
            "--out" => out = value("--out")?.into(),
            "--per-class" => per_class = value("--per-class")?.parse()?,
            "--tile-width" => config.tile_width = value("--tile-width")?.parse()?,
            "--seed" => config.seed = value("--seed")?.parse()?,
            "--min-purity" => config.min_purity = value("--min-purity")?.parse()?,
            "--min-purity-npv" => {
                config.min_purity_non_pliable = value("--min-purity-npv")?.parse()?
            }
            "--robot-views" => config.robot_views = value("--robot-views")?.parse()?,
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?}\n{USAGE}").into()),
        }
    }
    let mut generator = DatasetGenerator::new(config)?;
    let mut bar = ProgressBar::new("tiles", per_class * 4);
    let mut stderr = std::io::stderr();
    generator.write(&out, per_class, |done, _| bar.set(done, &mut stderr))?;
    let (views, tiles) = generator.stats();
    println!(
        "wrote {tiles} tiles ({} x {} px, {per_class} a class) to {} from {views} rendered views",
        config.tile_width,
        config.tile_width * 3 / 4,
        out.display()
    );
    Ok(())
}
