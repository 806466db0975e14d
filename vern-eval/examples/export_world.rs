//! Writes a generated world in the world-file format (version 1), for other tools to load or
//! edit and for `evaluate --world` and `lidar_scan --world` to read back: one of the paper's
//! four scenarios, or a world of the `mixed` or `occluded` family. `--png` also draws it from
//! above.
//!
//! ```text
//! cargo run --release -p vern-eval --example export_world -- --scenario 3 --seed 7 --out scenario3.json
//! cargo run --release -p vern-eval --example export_world -- --family occluded --seed 7 --out o7.json --png o7.png
//! ```

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use vern_sim::{FREE_WAY_CLEARANCE, FREE_WAY_MARGIN, Family, SENSOR_HEIGHT, Scenario, TopView};

/// Writes a scenario or a family's world, generated from a seed, as a world file.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// One of the paper's scenarios, 1 to 4.
    #[arg(
        long,
        value_name = "N",
        required_unless_present = "family",
        conflicts_with = "family"
    )]
    scenario: Option<Scenario>,
    /// A world of a family: mixed or occluded.
    #[arg(long, value_name = "NAME")]
    family: Option<Family>,
    /// The seed it is generated from (below 10000 for development, 20000-29999 for reported
    /// figures).
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// The world file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Also draw the world from above into this PNG.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
}

fn main() -> ExitCode {
    vern_eval::cli::exit_code(run(Args::parse()))
}

fn create_parent(path: &Path) -> std::io::Result<()> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::create_dir_all(dir),
        None => Ok(()),
    }
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let world = match (args.scenario, args.family) {
        (Some(s), _) => s.generate(args.seed),
        (None, Some(f)) => f.generate(args.seed),
        (None, None) => return Err("give --scenario N or --family NAME".into()),
    };
    create_parent(&args.out)?;
    world.save(&args.out)?;
    if let Some(png) = &args.png {
        create_parent(png)?;
        TopView::default().save(&world, &[], png)?;
    }
    eprintln!(
        "{}: {} objects, start to goal {:.2} m, {} buried, {} -> {}",
        world.name,
        world.objects.len(),
        world.start_goal_distance(),
        world.buried(SENSOR_HEIGHT).len(),
        if world.free_way(FREE_WAY_CLEARANCE, FREE_WAY_MARGIN) {
            "a free way around the grass"
        } else {
            "the grass is the only way"
        },
        args.out.display()
    );
    Ok(())
}
