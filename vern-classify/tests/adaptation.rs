//! Adaptation from experience: experienced tiles become references, held-out ones refit the
//! calibration, a reset restores the classifier bit for bit, and an adapted classifier saves
//! and loads with its way back.

use std::path::PathBuf;

use candle_core::Device;
use vern_classify::*;
use vern_core::{ExperiencedTile, RgbImageView, TileClassifier, TileGrid, VegetationClass};

fn committed() -> VegetationClassifier {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../weights/vern-small");
    VegetationClassifier::load(dir, &Device::Cpu).unwrap()
}

/// A 192 x 144 image of stripes whose colours and spacing follow `k`.
fn image(k: u32) -> Vec<u8> {
    let mut px = Vec::with_capacity(192 * 144 * 3);
    for y in 0..144u32 {
        for x in 0..192u32 {
            let band = ((x + 3 * y) / (4 + k % 7)) % 3;
            let base = [(40 + 13 * k) % 200, (90 + 29 * k) % 220, (20 + 7 * k) % 120];
            px.extend(base.iter().map(|&b| (b + 25 * band) as u8));
        }
    }
    px
}

/// The feature rows of image `k`'s quadrants.
fn rows(c: &mut VegetationClassifier, k: u32) -> Vec<Vec<f32>> {
    let px = image(k);
    let view = RgbImageView::new(192, 144, &px).unwrap();
    c.classify(view, TileGrid::QUADRANTS).unwrap();
    let f = c.features().unwrap();
    assert_eq!(f.dim, c.feature_dim());
    assert_eq!(f.len(), 4);
    (0..4).map(|i| f.row(i).unwrap().to_vec()).collect()
}

fn bits(c: &VegetationClassifier) -> (Vec<Vec<f32>>, Vec<VegetationClass>, Option<Calibration>) {
    let r = c.references();
    (
        r.embeddings().to_vec2::<f32>().unwrap(),
        r.labels().to_vec(),
        c.calibration().cloned(),
    )
}

#[test]
fn an_experienced_tile_is_classified_by_its_legs_label_until_reset() {
    let mut c = committed();
    assert_eq!(c.experience_margin(), DEFAULT_EXPERIENCE_MARGIN);
    c.set_experience_margin(0.0).unwrap();
    let before = bits(&c);
    let rows = rows(&mut c, 1);
    let px = image(1);
    let view = RgbImageView::new(192, 144, &px).unwrap();
    let was = c.classify(view, TileGrid::QUADRANTS).unwrap();
    // Teach each tile the class it was not called.
    let taught: Vec<VegetationClass> = was
        .iter()
        .map(|t| {
            let other = (t.class.index() + 2) % VegetationClass::COUNT;
            VegetationClass::from_index(other).unwrap()
        })
        .collect();
    let tiles: Vec<ExperiencedTile<'_>> = rows
        .iter()
        .zip(&taught)
        .map(|(r, &class)| ExperiencedTile { features: r, class })
        .collect();
    let summary = c.adapt(&tiles, &[]).unwrap();
    assert_eq!(summary.original_references, before.1.len());
    assert_eq!(summary.experienced.iter().sum::<usize>(), 4);
    assert_eq!(c.references().labels().len(), before.1.len() + 4);
    // Fewer held-out tiles than a bin: the calibration is the one it was built with.
    assert_eq!(c.calibration(), before.2.as_ref());
    // The classifier's own references, unadapted, say which grass a grass tile is.
    let own = committed();
    let dim = c.feature_dim() - 2;
    let own_grass = |i: usize| {
        let q = candle_core::Tensor::from_slice(&rows[i][..dim], (1, dim), &Device::Cpu).unwrap();
        let d = own.references().distances(&q).unwrap();
        let (s, g) = (
            d[0][VegetationClass::SparseGrass.index()],
            d[0][VegetationClass::DenseGrass.index()],
        );
        if s <= g {
            VegetationClass::SparseGrass
        } else {
            VegetationClass::DenseGrass
        }
    };
    let now = c.classify(view, TileGrid::QUADRANTS).unwrap();
    for (i, (t, want)) in now.iter().zip(&taught).enumerate() {
        // A solid is taught as it is; experienced grass makes a tile grass, of the kind the
        // own references are nearer.
        let want = if want.is_pliable() {
            own_grass(i)
        } else {
            *want
        };
        assert_eq!(t.class, want, "tile {i}");
        assert!(t.distance < 1e-3, "{}", t.distance);
    }
    // With a margin an experienced reference counts that much farther: the tiles are as
    // far from their own embeddings as the margin, or keep the class they were built with.
    c.set_experience_margin(0.5).unwrap();
    c.adapt(&tiles, &[]).unwrap();
    let far = c.classify(view, TileGrid::QUADRANTS).unwrap();
    for ((t, w), taught) in far.iter().zip(&was).zip(&taught) {
        if t.class.is_pliable() == taught.is_pliable() {
            assert!((t.distance - 0.5).abs() < 1e-3, "{}", t.distance);
        } else {
            assert_eq!(t.class, w.class);
        }
    }
    assert!(far.iter().zip(&was).any(|(t, w)| t.class == w.class));
    assert!(c.set_experience_margin(-1.0).is_err());
    c.reset_adaptation();
    assert!(c.adaptation().is_none());
    assert_eq!(bits(&c), before);
    assert_eq!(c.classify(view, TileGrid::QUADRANTS).unwrap(), was);
}

#[test]
fn held_out_tiles_refit_the_calibration_never_narrowing_its_bounds() {
    let mut c = committed();
    let built = c.calibration().cloned().unwrap();
    let mut all = Vec::new();
    for k in 0..12 {
        all.extend(rows(&mut c, k));
    }
    let dim = c.feature_dim() - 2;
    let labelled: Vec<ExperiencedTile<'_>> = all
        .iter()
        .enumerate()
        .map(|(i, r)| ExperiencedTile {
            features: r,
            class: VegetationClass::ALL[i % 2],
        })
        .collect();
    let (refs, held) = labelled.split_at(8);
    assert!(held.len() >= ADAPT_MIN_HELD_OUT);
    let summary = c.adapt(refs, held).unwrap();
    assert_eq!(summary.held_out, held.len());
    let cal = c.calibration().unwrap();
    assert_ne!(cal, &built);
    assert!(cal.ood_distance() >= built.ood_distance());
    let (r, b) = (cal.colour_range().unwrap(), built.colour_range().unwrap());
    assert!(r.chroma.0 <= b.chroma.0 && r.chroma.1 >= b.chroma.1);
    assert!(r.luma.0 <= b.luma.0 && r.luma.1 >= b.luma.1);
    for t in held {
        let colour = TileColour {
            chroma: t.features[dim],
            luma: t.features[dim + 1],
        };
        // 0.99 of 40 tiles leaves none out at either end.
        assert!(r.contains(colour), "{colour:?} outside {r:?}");
    }
    // A second adaptation replaces the first: references are the built ones plus these.
    let again = c.adapt(&labelled[..2], &[]).unwrap();
    assert_eq!(again.experienced.iter().sum::<usize>(), 2);
    assert_eq!(c.calibration(), Some(&built));
    c.reset_adaptation();
    assert_eq!(c.calibration(), Some(&built));
}

#[test]
fn rows_that_are_not_the_classifiers_features_are_refused_and_change_nothing() {
    let mut c = committed();
    let before = bits(&c);
    let dim = c.feature_dim();
    let short = vec![0.0; dim - 1];
    let mut long_vector = vec![0.0; dim];
    long_vector[0] = 2.0;
    let mut nan = vec![0.0; dim];
    nan[1] = f32::NAN;
    for (bad, says) in [(&short, "floats"), (&long_vector, "length"), (&nan, "NaN")] {
        let t = ExperiencedTile {
            features: bad,
            class: VegetationClass::Bush,
        };
        let err = c.adapt(&[t], &[]).unwrap_err().to_string();
        assert!(err.contains(says) && err.contains("reference 0"), "{err}");
        assert_eq!(bits(&c), before);
        assert!(c.adaptation().is_none());
    }
}

#[test]
fn an_adapted_classifier_saves_and_loads_with_its_way_back() {
    let mut c = committed();
    let built = bits(&c);
    let all: Vec<Vec<f32>> = (0..3).flat_map(|k| rows(&mut c, k)).collect();
    let tiles: Vec<ExperiencedTile<'_>> = all
        .iter()
        .map(|r| ExperiencedTile {
            features: r,
            class: VegetationClass::DenseGrass,
        })
        .collect();
    let summary = c.adapt(&tiles, &[]).unwrap();
    let dir = std::env::temp_dir().join(format!("vern-adapted-{}", std::process::id()));
    c.save(&dir).unwrap();
    let mut loaded = VegetationClassifier::load(&dir, &Device::Cpu).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(loaded.adaptation(), Some(summary));
    assert_eq!(bits(&loaded), bits(&c));
    let px = image(2);
    let view = RgbImageView::new(192, 144, &px).unwrap();
    assert_eq!(
        loaded.classify(view, TileGrid::QUADRANTS).unwrap(),
        c.classify(view, TileGrid::QUADRANTS).unwrap()
    );
    loaded.reset_adaptation();
    assert_eq!(bits(&loaded), built);
    assert_eq!(
        loaded.original_references().sources(),
        committed().references().sources()
    );
}

/// Writes image `k`'s top-left 64 x 64 as a PNG under `dir`.
fn tile_png(dir: &std::path::Path, k: u32) -> PathBuf {
    let px = image(k);
    let tile = image::RgbImage::from_fn(64, 64, |x, y| {
        let i = 3 * (y as usize * 192 + x as usize);
        image::Rgb([px[i], px[i + 1], px[i + 2]])
    });
    let path = dir.join(format!("tile_{k}.png"));
    tile.save(&path).unwrap();
    path
}

#[test]
fn added_reference_images_join_the_classifiers_own() {
    let dir = std::env::temp_dir().join(format!("vern-add-refs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = committed();
    let own = bits(&c);
    let files: Vec<(VegetationClass, PathBuf)> = [3, 4]
        .into_iter()
        .map(|k| (VegetationClass::Bush, tile_png(&dir, k)))
        .collect();
    let set = ImageSet::load(&files, 64);
    assert_eq!(set.len(), 2);
    c.add_reference_images(&set).unwrap();
    let after = bits(&c);
    // The own references stay first and unchanged; the new ones follow with their class.
    assert_eq!(after.0.len(), own.0.len() + 2);
    assert_eq!(after.0[..own.0.len()], own.0[..]);
    assert_eq!(after.1[..own.1.len()], own.1[..]);
    assert_eq!(after.1[own.1.len()..], [VegetationClass::Bush; 2]);
    assert!(
        after.2.is_none(),
        "the old calibration belonged to the old references"
    );
    assert!(c.adaptation().is_none());
    let sources = c.references().sources();
    assert!(sources[own.1.len()].ends_with("tile_3.png"), "{sources:?}");
    // Each added image is now its own nearest reference.
    for (class, d) in c.nearest_of_set(&set).unwrap() {
        assert_eq!(class, VegetationClass::Bush);
        assert!(d < 1e-3, "distance {d} to itself");
    }
    // An empty set and images of another size are refused, and change nothing.
    let empty = ImageSet::load(&[], 64);
    assert!(c.add_reference_images(&empty).is_err());
    let small = ImageSet::load(&files, 32);
    assert!(matches!(
        c.add_reference_images(&small),
        Err(ClassifyError::Input(_))
    ));
    assert_eq!(bits(&c).0.len(), own.0.len() + 2);
    std::fs::remove_dir_all(&dir).ok();
}
