//! A real photo the simulator never drew (`tests/photos`, CC0), through the committed
//! default weights: a tile the classifier cannot vouch for must not be confidently called
//! a solid, so the planner's cautious limits slow the robot there.

use std::path::PathBuf;

use vern_classify::candle_core::Device;
use vern_classify::{OOD_CONFIDENCE, VegetationClassifier};
use vern_core::{RgbImageView, TileClassifier, TileGrid};

fn default_weights() -> VegetationClassifier {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/vern-small");
    VegetationClassifier::load(dir, &Device::Cpu).unwrap()
}

fn classify(
    c: &mut VegetationClassifier,
    photo: &str,
    grid: TileGrid,
) -> Vec<vern_core::TileClassification> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/photos")
        .join(photo);
    let img = image::open(&path).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    c.classify(RgbImageView::new(w, h, img.as_raw()).unwrap(), grid)
        .unwrap()
}

#[test]
fn the_default_weights_are_calibrated() {
    let c = default_weights();
    let cal = c
        .calibration()
        .expect("weights/vern-small carries its calibration");
    assert!(cal.colour_range().is_some());
    // Confidence never rises with distance, and nothing is certain.
    let mut last = 1.0;
    for i in 0..=100 {
        let k = cal.confidence(i as f32 / 100.0, None);
        assert!(k <= last && k < 1.0, "{i}: {k}");
        last = k;
    }
}

#[test]
fn a_real_photo_of_grass_is_called_grass_or_given_low_confidence() {
    let mut c = default_weights();
    for grid in [TileGrid::QUADRANTS, TileGrid::new(4, 4).unwrap()] {
        for (i, t) in classify(&mut c, "grass.png", grid).iter().enumerate() {
            assert!(
                t.class.is_pliable() || t.kappa <= OOD_CONFIDENCE,
                "tile {i} of {grid:?}: {t:?}"
            );
        }
    }
}
