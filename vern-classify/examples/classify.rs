//! Classifies the tiles of an image with a trained classifier and draws the result, as the
//! VERN paper's Fig. 3 does: each tile outlined in green (pliable: grass) or red (bush,
//! tree), labelled with its class and confidence kappa. Prints one JSON line a tile.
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
use image::{Rgb, RgbImage};
use vern_classify::VegetationClassifier;
use vern_classify::candle_core::Device;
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
    let mut classifier = VegetationClassifier::load(&weights, &Device::Cpu).map_err(|e| {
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
        rect_outline(&mut img, u0, v0, u1, v1, t, color);
        let label = format!("{} {:.2}", tile.class.name().replace('_', " "), tile.kappa);
        let scale = 1.max(r.width() / 100);
        text(&mut img, u0 + 2 * t, v0 + 2 * t, &label, scale, color);
        println!(
            "{{\"tile\": {i}, \"class\": \"{}\", \"distance\": {:.4}, \"kappa\": {:.4}}}",
            tile.class.name(),
            tile.distance,
            tile.kappa
        );
    }
    img.save(&out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

fn rect_outline(img: &mut RgbImage, u0: u32, v0: u32, u1: u32, v1: u32, t: u32, c: [u8; 3]) {
    for v in v0..v1 {
        for u in u0..u1 {
            let edge = u < u0 + t || u + t >= u1 || v < v0 + t || v + t >= v1;
            if edge && u < img.width() && v < img.height() {
                img.put_pixel(u, v, Rgb(c));
            }
        }
    }
}

/// A 3 x 5 pixel font for the labels (lowercase letters of the class names, digits, '.').
fn glyph(ch: char) -> [u8; 5] {
    match ch {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        'a' => [2, 5, 7, 5, 5],
        'b' => [6, 5, 6, 5, 6],
        'd' => [6, 5, 5, 5, 6],
        'e' => [7, 4, 6, 4, 7],
        'g' => [3, 4, 5, 5, 3],
        'h' => [5, 5, 7, 5, 5],
        'n' => [5, 7, 7, 7, 5],
        'p' => [6, 5, 6, 4, 4],
        'r' => [6, 5, 6, 5, 5],
        's' => [3, 4, 2, 1, 6],
        't' => [7, 2, 2, 2, 2],
        'u' => [5, 5, 5, 5, 7],
        _ => [0; 5],
    }
}

/// Draws `s` at `(u, v)` on a dark box, each font pixel `scale` x `scale`.
fn text(img: &mut RgbImage, u: u32, v: u32, s: &str, scale: u32, c: [u8; 3]) {
    let (cw, chh) = (4 * scale, 7 * scale);
    let width = s.chars().count() as u32 * cw + scale;
    for y in v..(v + chh).min(img.height()) {
        for x in u..(u + width).min(img.width()) {
            img.put_pixel(x, y, Rgb([20, 20, 20]));
        }
    }
    for (k, ch) in s.chars().enumerate() {
        for (row, bits) in glyph(ch).iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let x = u + scale + k as u32 * cw + col * scale + dx;
                            let y = v + scale + row as u32 * scale + dy;
                            if x < img.width() && y < img.height() {
                                img.put_pixel(x, y, Rgb(c));
                            }
                        }
                    }
                }
            }
        }
    }
}
