//! What a user reads after training: the report of a classifier on a labelled set (as JSON,
//! as `predictions.csv`), the reliability diagram of a calibration and a grid of labelled
//! tiles with their predicted class and confidence, the wrong ones crossed out; and the small
//! bitmap font they are labelled with.

use std::fmt::Write as _;
use std::path::Path;

use image::{Rgb, RgbImage};
use serde_json::{Value, json};
use vern_core::VegetationClass;

use crate::calibrate::{Reliability, TileColour};
use crate::classifier::VegetationClassifier;
use crate::data::{IMAGENET_MEAN, IMAGENET_STD, ImageSet};
use crate::error::{ClassifyError, Result};
use crate::metrics::Metrics;

/// The bins of the reliability diagrams and of the calibration error in the reports.
pub const RELIABILITY_BINS: usize = 10;

/// The report of `classifier` on the labelled images of `set`, as JSON and as metrics:
/// `images`, `accuracy`, `macro_f1`, `confusion` (rows true, columns predicted, in
/// [`VegetationClass::ALL`]'s order), `per_class` (precision, recall, F1, support),
/// `ece` and `mean_confidence`, `reliability_bins` (count, confidence, accuracy) and
/// `out_of_distribution` (how many tiles the calibration finds unlike those it was fitted
/// on; `null` without a calibration).
///
/// # Errors
/// As [`VegetationClassifier::classify_set`].
pub fn set_report(classifier: &VegetationClassifier, set: &ImageSet) -> Result<(Value, Metrics)> {
    let tiles = classifier.classify_set(set)?;
    let m = Metrics::from_pairs(set.labels.iter().zip(&tiles).map(|(t, p)| (*t, p.class)));
    let right: Vec<(f32, bool)> = tiles
        .iter()
        .zip(&set.labels)
        .map(|(p, &t)| (p.kappa, p.class == t))
        .collect();
    let rel = Reliability::of(&right, RELIABILITY_BINS);
    let ood = classifier.calibration().map(|c| {
        tiles
            .iter()
            .zip(set.pixels.chunks_exact(per_image(set)))
            .filter(|(p, px)| {
                c.is_out_of_distribution(p.distance, TileColour::of_preprocessed(px, set.size))
            })
            .count()
    });
    let per_class: serde_json::Map<String, Value> = VegetationClass::ALL
        .iter()
        .zip(m.per_class())
        .map(|(c, s)| {
            let v = json!({
                "precision": s.precision, "recall": s.recall, "f1": s.f1, "support": s.support,
            });
            (c.name().to_owned(), v)
        })
        .collect();
    let bins: Vec<Value> = rel
        .bins
        .iter()
        .map(|b| json!({"count": b.count, "confidence": b.confidence, "accuracy": b.accuracy}))
        .collect();
    let r = json!({
        "images": set.len(), "accuracy": m.accuracy, "macro_f1": m.macro_f1,
        "confusion": m.confusion, "per_class": per_class, "ece": rel.ece,
        "mean_confidence": rel.confidence, "reliability_bins": bins,
        "out_of_distribution": ood,
    });
    Ok((r, m))
}

fn per_image(set: &ImageSet) -> usize {
    (3 * set.size * set.size).max(1)
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> ClassifyError + '_ {
    move |source| ClassifyError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `predictions.csv` of `classifier` on `set` to `path`: a line an image with its
/// file, true class, predicted class, confidence, distance to the nearest reference and
/// whether the calibration finds it out of distribution (empty without a calibration).
///
/// # Errors
/// As [`VegetationClassifier::classify_set`]; [`ClassifyError::Io`] when the file cannot be
/// written.
pub fn write_predictions(
    classifier: &VegetationClassifier,
    set: &ImageSet,
    path: &Path,
) -> Result<()> {
    let tiles = classifier.classify_set(set)?;
    let mut text =
        String::from("file,true_class,predicted_class,confidence,distance,out_of_distribution\n");
    for (((p, &t), file), px) in tiles
        .iter()
        .zip(&set.labels)
        .zip(&set.files)
        .zip(set.pixels.chunks_exact(per_image(set)))
    {
        let ood = classifier.calibration().map_or(String::new(), |c| {
            c.is_out_of_distribution(p.distance, TileColour::of_preprocessed(px, set.size))
                .to_string()
        });
        // A file name with a comma or quote is quoted, as CSV readers expect.
        let name = file.display().to_string();
        let name = if name.contains([',', '"', '\n']) {
            format!("\"{}\"", name.replace('"', "\"\""))
        } else {
            name
        };
        let _ = writeln!(
            text,
            "{name},{},{},{:.4},{:.4},{ood}",
            t.name(),
            p.class.name(),
            p.kappa,
            p.distance
        );
    }
    std::fs::write(path, text).map_err(io_error(path))
}

/// Draws `reliability.png` (the reliability diagram, titled "reliability on the `name`")
/// and `tiles.png` (up to 80 images of `set`, the classes in turn, with their predicted
/// class and confidence) of `classifier` on `set` into the folder `out`, and returns the
/// expected calibration error.
///
/// # Errors
/// As [`VegetationClassifier::classify_set`]; [`ClassifyError::Image`] when a picture
/// cannot be written.
pub fn write_pictures(
    classifier: &VegetationClassifier,
    set: &ImageSet,
    name: &str,
    out: &Path,
) -> Result<f64> {
    let preds: Vec<_> = classifier
        .classify_set(set)?
        .iter()
        .map(|p| (p.class, p.kappa))
        .collect();
    let tiles: Vec<(f32, bool)> = preds
        .iter()
        .zip(&set.labels)
        .map(|(&(p, k), &t)| (k, p == t))
        .collect();
    let rel = Reliability::of(&tiles, RELIABILITY_BINS);
    let save = |img: RgbImage, file: &str| {
        let path = out.join(file);
        img.save(&path)
            .map_err(|source| ClassifyError::Image { path, source })
    };
    save(
        reliability_diagram(&rel, &format!("reliability on the {name}")),
        "reliability.png",
    )?;
    // Every class in turn, so that the grid shows all four.
    let by = set.by_class();
    let mut order = Vec::new();
    for k in 0..by.iter().map(Vec::len).max().unwrap_or(0) {
        order.extend(by.iter().filter_map(|of| of.get(k).copied()));
    }
    order.truncate(80);
    let per = per_image(set);
    let sub = ImageSet {
        size: set.size,
        pixels: order
            .iter()
            .flat_map(|&i| set.pixels[i * per..(i + 1) * per].iter().copied())
            .collect(),
        labels: order.iter().map(|&i| set.labels[i]).collect(),
        files: order
            .iter()
            .filter_map(|&i| set.files.get(i).cloned())
            .collect(),
        skipped: Vec::new(),
    };
    let sub_preds: Vec<_> = order.iter().map(|&i| preds[i]).collect();
    save(tile_grid(&sub, &sub_preds, 10, 80), "tiles.png")?;
    Ok(rel.ece)
}

/// The colour each class is drawn in (sparse grass light green, dense grass dark green,
/// bush orange, tree brown).
pub fn class_color(class: VegetationClass) -> [u8; 3] {
    match class {
        VegetationClass::SparseGrass => [130, 225, 90],
        VegetationClass::DenseGrass => [30, 150, 55],
        VegetationClass::Bush => [235, 150, 40],
        VegetationClass::Tree => [150, 90, 45],
    }
}

const WRONG: [u8; 3] = [225, 30, 30];
const INK: [u8; 3] = [25, 25, 25];
const GRID: [u8; 3] = [220, 220, 220];
const BAR: [u8; 3] = [70, 120, 205];

/// A 3 x 5 pixel glyph: lowercase letters (uppercase is drawn as lowercase), digits and
/// `. , - + = : % / ( ) _`; anything else is blank.
fn glyph(ch: char) -> [u8; 5] {
    match ch.to_ascii_lowercase() {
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
        'a' => [2, 5, 7, 5, 5],
        'b' => [6, 5, 6, 5, 6],
        'c' => [7, 4, 4, 4, 7],
        'd' => [6, 5, 5, 5, 6],
        'e' => [7, 4, 6, 4, 7],
        'f' => [7, 4, 6, 4, 4],
        'g' => [3, 4, 5, 5, 3],
        'h' => [5, 5, 7, 5, 5],
        'i' => [7, 2, 2, 2, 7],
        'j' => [1, 1, 1, 5, 2],
        'k' => [5, 5, 6, 5, 5],
        'l' => [4, 4, 4, 4, 7],
        'm' => [5, 7, 7, 5, 5],
        'n' => [5, 7, 7, 7, 5],
        'o' => [2, 5, 5, 5, 2],
        'p' => [6, 5, 6, 4, 4],
        'q' => [2, 5, 5, 6, 3],
        'r' => [6, 5, 6, 5, 5],
        's' => [3, 4, 2, 1, 6],
        't' => [7, 2, 2, 2, 2],
        'u' => [5, 5, 5, 5, 7],
        'v' => [5, 5, 5, 5, 2],
        'w' => [5, 5, 7, 7, 5],
        'x' => [5, 5, 2, 5, 5],
        'y' => [5, 5, 2, 2, 2],
        'z' => [7, 1, 2, 4, 7],
        '.' => [0, 0, 0, 0, 2],
        ',' => [0, 0, 0, 2, 4],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '=' => [0, 7, 0, 7, 0],
        ':' => [0, 2, 0, 2, 0],
        '%' => [5, 1, 2, 4, 5],
        '/' => [1, 1, 2, 4, 4],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        '_' => [0, 0, 0, 0, 7],
        _ => [0; 5],
    }
}

/// The width in pixels of `s` drawn at `scale`.
pub fn text_width(s: &str, scale: u32) -> u32 {
    s.chars().count() as u32 * 4 * scale + scale
}

/// Draws `s` with its top left corner at `(u, v)`, each font pixel `scale` x `scale`, in
/// `color`, on a box of `background` if one is given; what falls outside the image is cut.
pub fn draw_text(
    img: &mut RgbImage,
    u: u32,
    v: u32,
    s: &str,
    scale: u32,
    color: [u8; 3],
    background: Option<[u8; 3]>,
) {
    let scale = scale.max(1);
    if let Some(bg) = background {
        fill(img, u, v, text_width(s, scale), 7 * scale, bg);
    }
    for (k, ch) in s.chars().enumerate() {
        for (row, bits) in glyph(ch).iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    let x = u + scale + (k as u32 * 4 + col) * scale;
                    let y = v + scale + row as u32 * scale;
                    fill(img, x, y, scale, scale, color);
                }
            }
        }
    }
}

/// Fills the rectangle at `(u, v)` of `w x h` pixels, cut to the image.
pub fn fill(img: &mut RgbImage, u: u32, v: u32, w: u32, h: u32, c: [u8; 3]) {
    let (x1, y1) = (
        u.saturating_add(w).min(img.width()),
        v.saturating_add(h).min(img.height()),
    );
    for y in v..y1 {
        for x in u..x1 {
            img.put_pixel(x, y, Rgb(c));
        }
    }
}

/// Outlines the rectangle `[u0, u1) x [v0, v1)` with a border `t` pixels thick.
pub fn outline(img: &mut RgbImage, (u0, v0, u1, v1): (u32, u32, u32, u32), t: u32, c: [u8; 3]) {
    let (w, h) = (u1.saturating_sub(u0), v1.saturating_sub(v0));
    fill(img, u0, v0, w, t, c);
    fill(img, u0, v1.saturating_sub(t), w, t, c);
    fill(img, u0, v0, t, h, c);
    fill(img, u1.saturating_sub(t), v0, t, h, c);
}

/// A line from `a` to `b`, `t` pixels thick, every `dash` pixels broken when `dash > 0`.
fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), t: u32, dash: u32, c: [u8; 3]) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as u32).max(1);
    for k in 0..=n {
        if dash > 0 && (k / dash) % 2 == 1 {
            continue;
        }
        let f = k as f64 / n as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
        if x >= 0.0 && y >= 0.0 {
            fill(img, x as u32, y as u32, t, t, c);
        }
    }
}

/// The reliability diagram: for each confidence bin, the share of its tiles classified
/// right (bars) against their mean confidence (red marks) and the diagonal a calibrated
/// classifier follows; below, how many tiles fell in each bin; the expected calibration
/// error in the title.
pub fn reliability_diagram(rel: &Reliability, title: &str) -> RgbImage {
    let (left, top, side, strip) = (56u32, 56u32, 400u32, 60u32);
    let summary = format!(
        "ece {:.3}, accuracy {:.3}, mean confidence {:.3}, {} tiles",
        rel.ece, rel.accuracy, rel.confidence, rel.count
    );
    let w = (left + side + 24)
        .max(text_width(title, 2) + 16)
        .max(text_width(&summary, 2) + 16);
    let h = top + side + strip + 96;
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    draw_text(&mut img, 8, 8, title, 2, INK, None);
    draw_text(&mut img, 8, 30, &summary, 2, INK, None);
    let px = |f: f64| (f.clamp(0.0, 1.0) * side as f64) as u32;
    for k in 0..=5 {
        let f = k as f64 / 5.0;
        fill(&mut img, left + px(f).min(side - 1), top, 1, side, GRID);
        fill(
            &mut img,
            left,
            top + side - px(f).min(side - 1) - 1,
            side,
            1,
            GRID,
        );
        let label = format!("{f:.1}");
        draw_text(
            &mut img,
            left + px(f).saturating_sub(10),
            top + side + 4,
            &label,
            2,
            INK,
            None,
        );
        draw_text(
            &mut img,
            8,
            top + side - px(f).saturating_sub(0) - 8,
            &label,
            2,
            INK,
            None,
        );
    }
    let nb = rel.bins.len().max(1) as u32;
    let bw = side / nb;
    let max_count = rel.bins.iter().map(|b| b.count).max().unwrap_or(0).max(1);
    for (k, b) in rel.bins.iter().enumerate() {
        let x0 = left + k as u32 * bw + 1;
        if b.count > 0 {
            let bh = px(b.accuracy);
            fill(&mut img, x0, top + side - bh, bw - 2, bh, BAR);
            let cy = top + side - px(b.confidence).min(side - 1) - 1;
            fill(&mut img, x0, cy.saturating_sub(1), bw - 2, 3, WRONG);
        }
        let sh = (b.count as f64 / max_count as f64 * (strip - 20) as f64) as u32;
        let base = top + side + strip;
        fill(&mut img, x0, base - sh, bw - 2, sh, [150, 150, 150]);
    }
    let o = (left as f64, (top + side) as f64);
    line(
        &mut img,
        o,
        ((left + side) as f64, top as f64),
        2,
        6,
        [120, 120, 120],
    );
    outline(&mut img, (left, top, left + side, top + side), 1, INK);
    draw_text(
        &mut img,
        left + side / 2 - 60,
        top + side + strip + 6,
        "confidence",
        2,
        INK,
        None,
    );
    // The legend.
    let ly = top + side + strip + 30;
    fill(&mut img, 8, ly + 2, 14, 10, BAR);
    draw_text(&mut img, 26, ly, "share right", 2, INK, None);
    fill(&mut img, 150, ly + 5, 14, 3, WRONG);
    draw_text(&mut img, 168, ly, "mean confidence", 2, INK, None);
    line(
        &mut img,
        (320.0, (ly + 6) as f64),
        (336.0, (ly + 6) as f64),
        2,
        0,
        [120, 120, 120],
    );
    draw_text(&mut img, 340, ly, "calibrated", 2, INK, None);
    fill(&mut img, 8, ly + 26, 14, 10, [150, 150, 150]);
    draw_text(
        &mut img,
        26,
        ly + 24,
        "tiles in the bin (lower strip)",
        2,
        INK,
        None,
    );
    img
}

/// A grid of up to `max` images of `set` (in order), each outlined in the colour of its
/// predicted class and labelled with it and its confidence; a wrong one is outlined and
/// crossed in red. `predictions[i]` is image `i`'s class and confidence. A legend of the
/// class colours is drawn below.
pub fn tile_grid(
    set: &ImageSet,
    predictions: &[(VegetationClass, f32)],
    columns: usize,
    max: usize,
) -> RgbImage {
    let n = set.len().min(predictions.len()).min(max);
    let cols = columns.clamp(1, n.max(1)) as u32;
    let rows = (n as u32).div_ceil(cols).max(1);
    let s = set.size as u32;
    let scale = (96 / s.max(1)).max(1);
    let cell = s * scale;
    let band = 22;
    let (pad, legend) = (4u32, 40u32);
    let w = (cols * (cell + pad) + pad).max(560);
    let h = rows * (cell + band + pad) + pad + legend;
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let plane = (s * s) as usize;
    let tiles = set
        .pixels
        .chunks_exact((3 * plane).max(1))
        .zip(predictions)
        .zip(&set.labels)
        .take(n);
    for (i, ((px, &(pred, conf)), &truth)) in tiles.enumerate() {
        let (r, c) = (i as u32 / cols, i as u32 % cols);
        let (u0, v0) = (pad + c * (cell + pad), pad + r * (cell + band + pad));
        for y in 0..cell {
            for x in 0..cell {
                let j = ((y / scale) * s + x / scale) as usize;
                let rgb: [u8; 3] = core::array::from_fn(|ch| {
                    let v = px[ch * plane + j] * IMAGENET_STD[ch] + IMAGENET_MEAN[ch];
                    (v.clamp(0.0, 1.0) * 255.0).round() as u8
                });
                img.put_pixel(u0 + x, v0 + y, Rgb(rgb));
            }
        }
        let right = pred == truth;
        let color = if right { class_color(pred) } else { WRONG };
        outline(&mut img, (u0, v0, u0 + cell, v0 + cell), 3, color);
        if !right {
            let (a, b) = ((u0 + 4) as f64, (u0 + cell - 6) as f64);
            let (p, q) = ((v0 + 4) as f64, (v0 + cell - 6) as f64);
            line(&mut img, (a, p), (b, q), 2, 0, WRONG);
            line(&mut img, (a, q), (b, p), 2, 0, WRONG);
        }
        let label = format!("{} {conf:.2}", short_name(pred));
        draw_text(
            &mut img,
            u0,
            v0 + cell + 1,
            &label,
            1,
            class_color(pred),
            Some(INK),
        );
        if !right {
            let truth = format!("is {}", short_name(truth));
            draw_text(&mut img, u0, v0 + cell + 10, &truth, 1, WRONG, Some(INK));
        }
    }
    let ly = h - legend + 8;
    let mut x = 8;
    for class in VegetationClass::ALL {
        fill(&mut img, x, ly + 2, 14, 10, class_color(class));
        let name = class.name().replace('_', " ");
        draw_text(&mut img, x + 18, ly, &name, 2, INK, None);
        x += 18 + text_width(&name, 2) + 14;
    }
    fill(&mut img, x, ly + 2, 14, 10, WRONG);
    draw_text(&mut img, x + 18, ly, "wrong (crossed)", 2, INK, None);
    img
}

/// A class's name short enough for a tile's label.
fn short_name(c: VegetationClass) -> &'static str {
    match c {
        VegetationClass::SparseGrass => "sparse",
        VegetationClass::DenseGrass => "dense",
        VegetationClass::Bush => "bush",
        VegetationClass::Tree => "tree",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_diagram_draws_bars_where_tiles_are() {
        let tiles: Vec<(f32, bool)> = (0..100).map(|k| (0.85, k % 5 != 0)).collect();
        let rel = Reliability::of(&tiles, 10);
        let img = reliability_diagram(&rel, "test");
        // The bar of bin 8 (0.8 to 0.9) reaches 0.8 of the plot's height in the bar colour.
        let (left, top, side) = (56, 56, 400);
        let x = left + 8 * 40 + 20;
        assert_eq!(img.get_pixel(x, top + side - 100).0, BAR);
        assert_ne!(img.get_pixel(left + 20, top + side - 100).0, BAR);
    }

    #[test]
    fn a_wrong_tile_is_outlined_in_red() {
        let size = 8;
        let set = ImageSet {
            size,
            pixels: vec![0.0; 2 * 3 * size * size],
            labels: vec![VegetationClass::Bush, VegetationClass::Tree],
            files: Vec::new(),
            skipped: Vec::new(),
        };
        let preds = [(VegetationClass::Bush, 0.9), (VegetationClass::Bush, 0.6)];
        let img = tile_grid(&set, &preds, 2, 10);
        let cell = 96;
        assert_eq!(img.get_pixel(5, 5).0, class_color(VegetationClass::Bush));
        assert_eq!(img.get_pixel(4 + cell + 4 + 1, 5).0, WRONG);
    }
}
