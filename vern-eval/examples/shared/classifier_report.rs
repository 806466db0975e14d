//! The report of a trained or recalibrated classifier that the `train` and `calibrate`
//! examples write: metrics and calibration error as JSON, the reliability diagram and a grid
//! of labelled tiles.

use std::path::Path;

use serde_json::json;
use vern_classify::{ImageSet, Metrics, Reliability, TileColour, VegetationClassifier, report};
use vern_core::VegetationClass;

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
    let per_class: serde_json::Map<String, serde_json::Value> = VegetationClass::ALL
        .iter()
        .zip(m.per_class())
        .map(|(c, s)| {
            let v = json!({
                "precision": s.precision, "recall": s.recall, "f1": s.f1, "support": s.support,
            });
            (c.name().to_owned(), v)
        })
        .collect();
    let bins: Vec<serde_json::Value> = rel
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

/// `predictions.csv` of `classifier` on `set`: a line an image with its file, true class,
/// predicted class, confidence, distance to the nearest reference and whether the
/// calibration finds it out of distribution (empty without a calibration).
pub fn write_predictions(
    classifier: &VegetationClassifier,
    set: &ImageSet,
    path: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    use std::fmt::Write as _;
    let tiles = classifier.classify_set(set)?;
    let per = (3 * set.size * set.size).max(1);
    let mut text =
        String::from("file,true_class,predicted_class,confidence,distance,out_of_distribution\n");
    for (((p, &t), file), px) in tiles
        .iter()
        .zip(&set.labels)
        .zip(&set.files)
        .zip(set.pixels.chunks_exact(per))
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
    std::fs::write(path, text)?;
    Ok(())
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
