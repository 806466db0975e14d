//! The report of a trained or recalibrated classifier that the `train` and `calibrate`
//! examples write: metrics and calibration error as JSON, the reliability diagram and a grid
//! of labelled tiles.

use std::path::Path;

use serde_json::json;
use vern_classify::{ImageSet, Metrics, Reliability, TileColour, VegetationClassifier, report};

/// Accuracy, macro F1, the confusion matrix and the calibration error of `classifier` on
/// `set`, as JSON and as metrics.
pub fn set_report(
    classifier: &VegetationClassifier,
    set: &ImageSet,
) -> Result<(serde_json::Value, Metrics), Box<dyn std::error::Error>> {
    let tiles = classifier.classify_set(set)?;
    let m = Metrics::from_pairs(set.labels.iter().zip(&tiles).map(|(t, p)| (*t, p.class)));
    let right: Vec<(f32, bool)> = tiles
        .iter()
        .zip(&set.labels)
        .map(|(p, &t)| (p.kappa, p.class == t))
        .collect();
    let rel = Reliability::of(&right, 10);
    // Out of distribution: too far from every reference, or of a colour unlike the
    // calibration tiles'.
    let per = 3 * set.size * set.size;
    let ood = classifier.calibration().map(|c| {
        tiles
            .iter()
            .zip(set.pixels.chunks_exact(per.max(1)))
            .filter(|(p, px)| {
                c.is_out_of_distribution(p.distance, TileColour::of_preprocessed(px, set.size))
            })
            .count()
    });
    let r = json!({
        "images": set.len(), "accuracy": m.accuracy, "macro_f1": m.macro_f1,
        "confusion": m.confusion, "ece": rel.ece, "mean_confidence": rel.confidence,
        "out_of_distribution": ood,
    });
    Ok((r, m))
}

/// `reliability.png` and `tiles.png` of `classifier` on `set` into `out`.
pub fn write_pictures(
    classifier: &VegetationClassifier,
    set: &ImageSet,
    name: &str,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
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
    let rel = Reliability::of(&tiles, 10);
    let path = out.join("reliability.png");
    report::reliability_diagram(&rel, &format!("reliability on the {name}")).save(&path)?;
    eprintln!(
        "wrote {}: expected calibration error {:.3}",
        path.display(),
        rel.ece
    );
    // Every class in turn, so that the grid shows all four.
    let by = set.by_class();
    let mut order = Vec::new();
    for k in 0..by.iter().map(Vec::len).max().unwrap_or(0) {
        order.extend(by.iter().filter_map(|of| of.get(k).copied()));
    }
    order.truncate(80);
    let sub = ImageSet {
        size: set.size,
        pixels: order
            .iter()
            .flat_map(|&i| {
                let per = 3 * set.size * set.size;
                set.pixels[i * per..(i + 1) * per].iter().copied()
            })
            .collect(),
        labels: order.iter().map(|&i| set.labels[i]).collect(),
        files: order
            .iter()
            .filter_map(|&i| set.files.get(i).cloned())
            .collect(),
        skipped: Vec::new(),
    };
    let sub_preds: Vec<_> = order.iter().map(|&i| preds[i]).collect();
    let path = out.join("tiles.png");
    report::tile_grid(&sub, &sub_preds, 10, 80).save(&path)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}
