//! Builds the vegetation-aware cost map of a small scene and writes its layers as PNGs.
//!
//! The scene (robot at the centre, facing right in the pictures): dense grass ahead on the
//! left, a tree ahead on the right, a bush near on the left, sparse grass near on the right and
//! a bush behind the robot that the camera cannot see. A VLP-16-like lidar scans it; the four
//! image quadrants get fixed classifications (what a classifier would say); the pipeline
//! writes `c_low.png`, `c_mid.png`, `c_high.png`, `c_crit.png` and `c_va.png` (tile footprints
//! outlined in blue, the robot in black), each with its title, a legend of the colour scale and
//! a 1 m scale bar, and `layers.png`, all five side by side.
//!
//! ```text
//! cargo run --release -p vern-eval --example costmap_scene [-- --out DIR]
//! ```

use std::path::PathBuf;

use std::process::ExitCode;

use clap::Parser;
use vern_core::{GridGeometry, Pose2, TileClassification, TileGrid, VegetationClass};
use vern_costmap::{
    Camera, ColorScale, FrameInput, LidarSlicer, Picture, SliceConfig, Slices, TileFootprints,
    VegetationConfig, VegetationCostmap,
};
use vern_eval::figure::{LegendEntry, Swatch, framed, side_by_side};
use vern_eval::scenes;
use vern_sim::{Lidar, LidarConfig, SimRng, World};

/// Every cost-map layer of a small scene, as PNGs.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// Where the pictures go.
    #[arg(long, value_name = "DIR", default_value = "out/costmap_scene")]
    out: PathBuf,
}

const TILE: [u8; 3] = [40, 90, 220];
const ROBOT: [u8; 3] = [0, 0, 0];

fn main() -> ExitCode {
    vern_eval::cli::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let out = args.out;
    std::fs::create_dir_all(&out)?;

    // 10 m x 10 m around the robot at 5 cm; the default camera; the paper's 2 x 2 quadrants.
    let geometry = GridGeometry::centered(200, 200, 0.05)?;
    let camera = Camera::default();
    let footprints = TileFootprints::compute(&camera, TileGrid::QUADRANTS, &geometry)?;
    let mut costmap = VegetationCostmap::new(VegetationConfig::default(), footprints)?;
    let bands = SliceConfig::default();
    let mut slicer = LidarSlicer::new(bands, geometry, &vern_core::Body::spot())?;
    let mut slices = Slices::new(geometry);

    // The robot stands at the world's origin facing +x, so robot frame and world frame agree.
    let world = scenes::costmap_example();
    let mut lidar = Lidar::new(LidarConfig::default())?;
    let scan = lidar.scan(&world, world.start, &mut SimRng::new(7));
    let stats = slicer.slice(&scan.points, &mut slices)?;

    // What a classifier would say of Q1..Q4 (class, distance d_i, kappa = exp(-2 d_i)).
    let tiles = [
        TileClassification::from_distance(VegetationClass::DenseGrass, 0.12, 2.0)?,
        TileClassification::from_distance(VegetationClass::Tree, 0.08, 2.0)?,
        TileClassification::from_distance(VegetationClass::Bush, 0.15, 2.0)?,
        TileClassification::from_distance(VegetationClass::SparseGrass, 0.30, 2.0)?,
    ];
    costmap.update(&FrameInput {
        slices: &slices,
        tiles: Some(&tiles),
        pose: Pose2::default(),
        time: 0.0,
        unsafe_spots: &[],
    })?;

    let scale = ColorScale::from_weights(&costmap.config().weights);
    let k = 2;
    let mut pictures = vec![
        ("c_low", Picture::from_layer(&slices.low, 100.0, &scale, k)),
        ("c_mid", Picture::from_layer(&slices.mid, 100.0, &scale, k)),
        (
            "c_high",
            Picture::from_layer(&slices.high, 100.0, &scale, k),
        ),
        (
            "c_crit",
            Picture::from_layer(costmap.crit(), 300.0, &scale, k),
        ),
    ];
    let mut va = Picture::from_layer(costmap.costmap(), 100.0, &scale, k);
    for t in 0..TileGrid::QUADRANTS.len() {
        va.outline(costmap.footprints().cell_indices(t), TILE);
    }
    va.mark(nalgebra::Point2::new(0.0, 0.0), 0.2, ROBOT);
    pictures.push(("c_va", va));
    let band = |name: &str, b: vern_costmap::Band| {
        format!(
            "{name}: lidar returns {:.2} to {:.2} m above the ground",
            b.z_min, b.z_max
        )
    };
    let titles = [
        band("c_low", bands.low),
        band("c_mid", bands.mid),
        band("c_high", bands.high),
        "c_crit: c_low + c_mid + c_high, drawn over 0..300".to_owned(),
        "c_va: c_crit cleared by the tiles' classes".to_owned(),
    ];
    let scale_legend: Vec<LegendEntry> = scale
        .legend()
        .into_iter()
        .map(|(label, c)| LegendEntry::new(label, Swatch::Fill(c)))
        .collect();
    let mut framed_all = Vec::new();
    for ((name, p), title) in pictures.iter().zip(titles) {
        let mut legend = scale_legend.clone();
        if *name == "c_va" {
            legend.push(LegendEntry::new("tile footprint", Swatch::Outline(TILE)));
            legend.push(LegendEntry::new("robot", Swatch::Fill(ROBOT)));
        }
        let title = format!("{title}\nrobot at the centre, facing right");
        let figure = framed(p.image(), &title, p.px_per_m(), &legend);
        let path = out.join(format!("{name}.png"));
        figure
            .save(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        framed_all.push(figure);
    }
    let path = out.join("layers.png");
    side_by_side(&framed_all, 8)
        .save(&path)
        .map_err(|e| format!("{}: {e}", path.display()))?;

    println!(
        "cloud: {} points, {} used, {} no return, {} self, {} out of band, {} off grid",
        stats.points,
        stats.used,
        stats.non_finite,
        stats.self_filtered,
        stats.out_of_band,
        stats.out_of_grid
    );
    let s = costmap.stats();
    println!(
        "C_VA: {} obstacle cells, {} cleared by the tiles, {} keep C_low, lethal threshold {:.1}",
        s.obstacle_cells,
        s.classified_now,
        s.unclassified,
        costmap.lethal_threshold()
    );
    for (t, r) in costmap.regions().iter().enumerate() {
        println!(
            "{}: {:<12} kappa {:.2}  h {:.2} rad  cost {:5.1}  ({} cells, truth under its centre: {})",
            TileGrid::QUADRANTS.label(t),
            r.class.name(),
            r.kappa,
            costmap.heights()[t],
            r.cost,
            r.cells.len(),
            footprint_truth(&world, &geometry, &r.cells),
        );
    }
    println!(
        "wrote {}/{{c_low,c_mid,c_high,c_crit,c_va,layers}}.png",
        out.display()
    );
    Ok(())
}

/// The true class of the scene at the centroid of a footprint, for the printout.
fn footprint_truth(world: &World, geometry: &GridGeometry, cells: &[vern_core::Cell]) -> String {
    let mut counts = [0usize; 4];
    for c in cells {
        if let Some(p) = geometry.cell_center(*c)
            && let Some(class) = scenes::class_at(world, p.x, p.y)
        {
            counts[class.index()] += 1;
        }
    }
    match (0..4).max_by_key(|&i| counts[i]).filter(|&i| counts[i] > 0) {
        Some(i) => VegetationClass::from_index(i)
            .map_or("-", |c| c.name())
            .to_string(),
        None => "free".to_string(),
    }
}
