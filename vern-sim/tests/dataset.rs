//! The training set: its layout on disk, and that its classes are a perception problem
//! that colour alone does not solve.

use vern_core::VegetationClass;
use vern_sim::dataset::{DatasetConfig, DatasetGenerator};

/// Mean colour, and mean colour plus three texture statistics (horizontal and vertical
/// gradient energy of the luminance, its spread).
fn features(img: &image::RgbImage) -> (Vec<f64>, Vec<f64>) {
    let (w, h) = (img.width(), img.height());
    let mut m = [0.0; 3];
    for p in img.pixels() {
        for c in 0..3 {
            m[c] += p[c] as f64 / 255.0;
        }
    }
    let n = (w * h) as f64;
    let m = m.map(|v| v / n);
    let l = |u: u32, v: u32| {
        let p = img.get_pixel(u, v);
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 765.0
    };
    let (mut gx, mut gy, mut s, mut s2) = (0.0, 0.0, 0.0, 0.0);
    for v in 0..h - 1 {
        for u in 0..w - 1 {
            gx += (l(u + 1, v) - l(u, v)).abs();
            gy += (l(u, v + 1) - l(u, v)).abs();
            s += l(u, v);
            s2 += l(u, v) * l(u, v);
        }
    }
    let k = ((w - 1) * (h - 1)) as f64;
    let sd = (s2 / k - (s / k).powi(2)).max(0.0).sqrt();
    let colour = m.to_vec();
    let mut texture = colour.clone();
    texture.extend([4.0 * gx / k, 4.0 * gy / k, 2.0 * sd]);
    (colour, texture)
}

/// Accuracy of a nearest-centroid classifier trained on `train`, tested on `test`, on
/// features standardised with the training set's mean and spread.
fn nearest_centroid(train: &[(usize, Vec<f64>)], test: &[(usize, Vec<f64>)]) -> f64 {
    let dim = train[0].1.len();
    let n_tr = train.len() as f64;
    let mean: Vec<f64> = (0..dim)
        .map(|i| train.iter().map(|t| t.1[i]).sum::<f64>() / n_tr)
        .collect();
    let sd: Vec<f64> = (0..dim)
        .map(|i| {
            let v = train
                .iter()
                .map(|t| (t.1[i] - mean[i]).powi(2))
                .sum::<f64>()
                / n_tr;
            v.sqrt().max(1e-9)
        })
        .collect();
    let z = |f: &[f64]| {
        (0..dim)
            .map(|i| (f[i] - mean[i]) / sd[i])
            .collect::<Vec<_>>()
    };
    let train: Vec<(usize, Vec<f64>)> = train.iter().map(|(k, f)| (*k, z(f))).collect();
    let test: Vec<(usize, Vec<f64>)> = test.iter().map(|(k, f)| (*k, z(f))).collect();
    let mut c = vec![vec![0.0; dim]; 4];
    let mut n = [0.0; 4];
    for (k, f) in &train {
        for i in 0..dim {
            c[*k][i] += f[i];
        }
        n[*k] += 1.0;
    }
    for k in 0..4 {
        for v in &mut c[k] {
            *v /= n[k];
        }
    }
    let d = |f: &[f64], k: usize| (0..dim).map(|i| (f[i] - c[k][i]).powi(2)).sum::<f64>();
    let ok = test
        .iter()
        .filter(|(k, f)| (0..4).min_by(|a, b| d(f, *a).total_cmp(&d(f, *b))) == Some(*k))
        .count();
    ok as f64 / test.len() as f64
}

#[test]
fn mean_colour_does_not_separate_the_classes_but_texture_helps() {
    let mut g = DatasetGenerator::new(DatasetConfig {
        tile_width: 48,
        seed: 42,
        ..DatasetConfig::default()
    })
    .unwrap();
    let (mut colour, mut texture) = (Vec::new(), Vec::new());
    for _ in 0..60 {
        for class in VegetationClass::ALL {
            let t = g.tile(class).unwrap();
            assert_eq!(t.class, class);
            assert_eq!(t.truth.class(), Some(class));
            let (c, x) = features(&t.image);
            colour.push((class.index(), c));
            texture.push((class.index(), x));
        }
    }
    let split = |v: &[(usize, Vec<f64>)]| {
        let (a, b): (Vec<_>, Vec<_>) = v
            .iter()
            .cloned()
            .enumerate()
            .partition(|(i, _)| (i / 4) % 2 == 0);
        (
            a.into_iter().map(|x| x.1).collect::<Vec<_>>(),
            b.into_iter().map(|x| x.1).collect::<Vec<_>>(),
        )
    };
    let (ctr, cte) = split(&colour);
    let (ttr, tte) = split(&texture);
    let acc_colour = nearest_centroid(&ctr, &cte);
    let acc_texture = nearest_centroid(&ttr, &tte);
    eprintln!("nearest centroid: mean colour {acc_colour:.3}, with texture {acc_texture:.3}");
    assert!(
        acc_colour < 0.70,
        "mean colour separates the classes: {acc_colour}"
    );
    // Better than chance (0.25) on colour: the classes are not pure noise either.
    assert!(acc_colour > 0.3, "{acc_colour}");
    assert!(
        acc_texture > acc_colour + 0.05,
        "texture adds nothing: {acc_texture} vs {acc_colour}"
    );
}

#[test]
fn write_lays_out_a_folder_per_class() {
    let root = std::env::temp_dir().join(format!("vern-sim-dataset-{}", std::process::id()));
    let mut g = DatasetGenerator::new(DatasetConfig {
        tile_width: 16,
        ..DatasetConfig::default()
    })
    .unwrap();
    let mut calls = Vec::new();
    g.write(&root, 2, |done, total| calls.push((done, total)))
        .unwrap();
    assert_eq!(calls.last(), Some(&(8, 8)));
    for class in VegetationClass::ALL {
        let dir = root.join(class.name());
        let n = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(n, 2, "{}", dir.display());
        let img = image::open(dir.join(format!("{}_0001.png", class.name()))).unwrap();
        assert_eq!((img.width(), img.height()), (16, 12));
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn bad_dataset_configs_are_rejected() {
    for c in [
        DatasetConfig {
            tile_width: 4,
            ..DatasetConfig::default()
        },
        DatasetConfig {
            min_purity: 1.5,
            ..DatasetConfig::default()
        },
        DatasetConfig {
            min_purity_non_pliable: -0.1,
            ..DatasetConfig::default()
        },
    ] {
        assert!(DatasetGenerator::new(c).is_err());
    }
}

#[test]
fn non_pliable_tiles_have_their_own_purity() {
    // Bush and tree tiles down to a fifth of their class; grass tiles keep the grass purity.
    let mut g = DatasetGenerator::new(DatasetConfig {
        tile_width: 24,
        seed: 3,
        min_purity_non_pliable: 0.2,
        ..DatasetConfig::default()
    })
    .unwrap();
    let mut below_grass_purity = 0;
    for _ in 0..12 {
        for class in VegetationClass::ALL {
            let tile = g.tile(class).unwrap();
            assert_eq!(tile.class, class);
            let purity = tile.truth.purity();
            if class.is_pliable() {
                assert!(purity >= 0.45, "{class:?} tile of purity {purity}");
            } else {
                assert!(purity >= 0.2, "{class:?} tile of purity {purity}");
                below_grass_purity += usize::from(purity < 0.45);
            }
        }
    }
    assert!(
        below_grass_purity > 0,
        "some bush or tree tiles show less than 0.45 of their class"
    );
}
