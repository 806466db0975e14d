//! Classifies the tiles of an image with a trained classifier and draws the result, as the
//! VERN paper's Fig. 3 does: each tile outlined in green (pliable: grass) or red (bush,
//! tree), labelled with its class and confidence kappa ("unsure" where the calibration
//! finds the tile unlike every tile it was fitted on). Prints one JSON line a tile.
//!
//! ```text
//! cargo run --release -p vern-classify --example classify -- --weights out/classifier --image view.png --out tiles.png [--grid 2x2]
//! ```
//!
//! `--weights DIR` is a folder written by the `train` example (`classifier.safetensors` and
//! `classifier.json`); `--grid RxC` cuts the image into R rows and C columns of tiles
//! (default 2x2, the paper's quadrants).

mod common;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use vern_classify::DeviceChoice;
use vern_classify::report::{draw_text, outline};
use vern_classify::{OOD_CONFIDENCE, VegetationClassifier};
use vern_core::{RgbImageView, TileGrid};

/// Classifies the tiles of an image with a trained classifier and draws each tile's class and
/// confidence on it; prints one JSON line a tile.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// The classifier folder (classifier.safetensors and classifier.json, as the train example
    /// writes them; the committed one is weights/vern-small).
    #[arg(long, value_name = "DIR")]
    weights: PathBuf,
    /// Where the network runs: cpu, cuda or cuda:N (a GPU needs a build with the `cuda`
    /// feature).
    #[arg(long, value_name = "DEVICE", default_value = "cpu")]
    device: DeviceChoice,
    /// The image: PNG, JPEG, WebP or BMP, any size.
    #[arg(long, value_name = "FILE")]
    image: PathBuf,
    /// Where the drawn image goes (PNG).
    #[arg(long, value_name = "FILE", default_value = "out/classified.png")]
    out: PathBuf,
    /// The tile grid, rows x columns (2x2: the paper's quadrants).
    #[arg(long, value_name = "RxC", default_value = "2x2", value_parser = parse_grid)]
    grid: TileGrid,
}

fn parse_grid(s: &str) -> Result<TileGrid, String> {
    let bad = || format!("{s:?} is not a tile grid like 2x2");
    let (r, c) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (r, c) = (
        r.trim().parse().map_err(|_| bad())?,
        c.trim().parse().map_err(|_| bad())?,
    );
    TileGrid::new(r, c).map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    common::exit_code(run(Args::parse()))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let (weights, input, out, grid) = (args.weights, args.image, args.out, args.grid);
    let mut classifier =
        VegetationClassifier::load(&weights, &args.device.open()?).map_err(|e| {
            format!(
                "the classifier in {} could not be loaded: {e}",
                weights.display()
            )
        })?;
    let mut img = image::open(&input)
        .map_err(|e| format!("{} could not be read as an image: {e}", input.display()))?
        .to_rgb8();
    let (w, h) = img.dimensions();
    let tiles = {
        let view = RgbImageView::new(w, h, img.as_raw())?;
        classifier.classify_tiles(view, grid)?
    };
    let t = 2.max(w.min(h) / 160);
    for (i, tile) in tiles.iter().enumerate() {
        let Some(r) = grid.tile_rect(i, w, h)? else {
            continue;
        };
        let color = if tile.class.is_pliable() {
            [40, 210, 60]
        } else {
            [230, 40, 40]
        };
        let inset = |a: u32, b: u32| (a + t, b.saturating_sub(t));
        let (u0, u1) = inset(r.u0, r.u1);
        let (v0, v1) = inset(r.v0, r.v1);
        outline(&mut img, (u0, v0, u1, v1), t, color);
        // Out of distribution: the calibration holds the tile to the chance level.
        let unsure = classifier.calibration().is_some() && tile.kappa <= OOD_CONFIDENCE;
        let label = format!(
            "{} {:.2}{}",
            tile.class.name().replace('_', " "),
            tile.kappa,
            if unsure { " unsure" } else { "" }
        );
        let scale = 1.max(r.width() / 100);
        draw_text(
            &mut img,
            u0 + 2 * t,
            v0 + 2 * t,
            &label,
            scale,
            color,
            Some([20, 20, 20]),
        );
        println!(
            "{{\"tile\": {i}, \"class\": \"{}\", \"distance\": {:.4}, \"kappa\": {:.4}, \"out_of_distribution\": {unsure}}}",
            tile.class.name(),
            tile.distance,
            tile.kappa
        );
    }
    img.save(&out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
