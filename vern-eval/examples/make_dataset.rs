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
//! cargo run --release -p vern-eval --example make_dataset -- --out DIR [--per-class N] [--tile-width W]
//!     [--seed S] [--min-purity P] [--min-purity-npv P] [--robot-views F]
//!     [--family mixed|occluded] [--world-seeds LO..HI]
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
//!   classifier was trained with 0.5);
//! - `--family mixed|occluded`: draw the worlds from that family instead of the four
//!   scenarios;
//! - `--world-seeds LO..HI`: draw the world seeds from `[LO, HI)` (default: any 64-bit seed),
//!   so that the classifier is trained on worlds it is not evaluated on.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

use vern_eval::progress::ProgressBar;
use vern_sim::Family;
use vern_sim::dataset::{DatasetConfig, DatasetGenerator, WorldSource};

/// Writes a labelled training set of the four vegetation classes, a folder per class, rendered
/// by the simulator.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Where to write: OUT/sparse_grass, OUT/dense_grass, OUT/bush, OUT/tree.
    #[arg(long, value_name = "DIR", default_value = "out/dataset")]
    out: PathBuf,
    /// Tiles of each class.
    #[arg(long, value_name = "N", default_value_t = 300,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    per_class: u64,
    /// Tile width in pixels; tiles are 4:3, like the camera's quadrants.
    #[arg(long, value_name = "W", default_value_t = 96)]
    tile_width: u32,
    /// The seed of worlds, viewpoints and light: the same seed writes the same files.
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// The smallest share of a grass tile its class must cover.
    #[arg(long, value_name = "P", default_value = "0.45", value_parser = vern_eval::cli::parse_unit)]
    min_purity: f64,
    /// The same for bush and tree tiles (0.2 is the share at which the evaluation counts a
    /// tile as non-pliable).
    #[arg(long, value_name = "P", default_value = "0.45", value_parser = vern_eval::cli::parse_unit)]
    min_purity_npv: f64,
    /// The share of views from the robot's own camera mount on its way from a scenario's
    /// start to its goal (the committed classifier was trained with 0.5).
    #[arg(long, value_name = "F", default_value = "0", value_parser = vern_eval::cli::parse_unit)]
    robot_views: f64,
    /// Draw the worlds from this family (mixed or occluded) instead of the four scenarios.
    #[arg(long, value_name = "NAME")]
    family: Option<Family>,
    /// Draw the world seeds from [LO, HI) (default: any 64-bit seed), e.g. 0..5000 to keep
    /// the training worlds among the development seeds.
    #[arg(long, value_name = "LO..HI", value_parser = parse_range)]
    world_seeds: Option<(u64, u64)>,
    /// The season the worlds are seen in (summer, autumn); the committed weights were trained
    /// on summer.
    #[arg(long, value_name = "SEASON", default_value = "summer")]
    season: vern_sim::Season,
}

fn parse_range(s: &str) -> Result<(u64, u64), String> {
    let bad = || format!("{s:?} is not a seed range LO..HI with LO < HI");
    let (lo, hi) = s.split_once("..").ok_or_else(bad)?;
    let lo: u64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: u64 = hi.trim().parse().map_err(|_| bad())?;
    if lo < hi { Ok((lo, hi)) } else { Err(bad()) }
}

fn main() -> ExitCode {
    vern_eval::cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let out = args.out;
    let per_class = args.per_class as usize;
    let config = DatasetConfig {
        tile_width: args.tile_width,
        seed: args.seed,
        min_purity: args.min_purity,
        min_purity_non_pliable: args.min_purity_npv,
        robot_views: args.robot_views,
        source: args
            .family
            .map_or(WorldSource::Scenarios, WorldSource::Family),
        world_seeds: args.world_seeds,
        season: args.season,
        ..DatasetConfig::default()
    };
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
