//! Confidence that means how often the class is right: a monotone map from the distance
//! `d_i` to a confidence, fitted on labelled tiles the network did not train on, with the
//! bounds beyond which a tile is out of distribution (its distance, its colour); and the
//! reliability of a set of confidences (expected calibration error, per-bin accuracy).

use serde_json::Value;
use vern_core::VegetationClass;

use crate::data::{IMAGENET_MEAN, IMAGENET_STD};
use crate::error::{ClassifyError, Result};
use crate::spec::CalibrationSpec;

/// A tile's colour, as the camera gave it: the mean chroma (the largest minus the smallest
/// of R, G, B) and the mean luma (ITU-R 601), each in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileColour {
    /// Mean chroma: 0 for a grey (monochrome or infrared) image.
    pub chroma: f32,
    /// Mean luma.
    pub luma: f32,
}

impl TileColour {
    /// The colour of a preprocessed tile (`3 * size * size` ImageNet-normalised floats,
    /// channel-major); `None` for a buffer of another length or an empty tile.
    pub fn of_preprocessed(px: &[f32], size: usize) -> Option<Self> {
        let plane = size * size;
        if plane == 0 || px.len() != 3 * plane {
            return None;
        }
        let (mut chroma, mut luma) = (0.0f64, 0.0f64);
        for i in 0..plane {
            let v: [f32; 3] =
                core::array::from_fn(|c| px[c * plane + i] * IMAGENET_STD[c] + IMAGENET_MEAN[c]);
            let (hi, lo) = (v[0].max(v[1]).max(v[2]), v[0].min(v[1]).min(v[2]));
            chroma += (hi - lo) as f64;
            luma += (0.299 * v[0] + 0.587 * v[1] + 0.114 * v[2]) as f64;
        }
        Some(Self {
            chroma: (chroma / plane as f64) as f32,
            luma: (luma / plane as f64) as f32,
        })
    }
}

/// The range of colours the fitting tiles spanned; a tile outside it was taken by a camera,
/// or in a light, that the classifier has not seen (a monochrome or infrared image has no
/// chroma, night has little luma).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColourRange {
    /// The lowest and highest mean chroma.
    pub chroma: (f32, f32),
    /// The lowest and highest mean luma.
    pub luma: (f32, f32),
}

impl ColourRange {
    /// The range spanned by the central `share` of `colours` in each statistic (`share`
    /// 0.99 leaves out half a percent at each end); `None` for no colours.
    pub fn fit(colours: &[TileColour], share: f64) -> Option<Self> {
        if colours.is_empty() {
            return None;
        }
        let tail = ((1.0 - share.clamp(0.0, 1.0)) / 2.0).max(0.0);
        let bounds = |mut v: Vec<f32>| {
            v.sort_by(f32::total_cmp);
            let n = v.len();
            let k = ((tail * n as f64).floor() as usize).min(n - 1);
            (v[k], v[n - 1 - k])
        };
        Some(Self {
            chroma: bounds(colours.iter().map(|c| c.chroma).collect()),
            luma: bounds(colours.iter().map(|c| c.luma).collect()),
        })
    }

    /// `true` when `c` lies within the range (NaN does not).
    pub fn contains(&self, c: TileColour) -> bool {
        let within = |v: f32, (lo, hi): (f32, f32)| v >= lo && v <= hi;
        within(c.chroma, self.chroma) && within(c.luma, self.luma)
    }
}

/// How [`Calibration::fit`] fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationConfig {
    /// Tiles a bin before the monotone fit (default 40: a bin's accuracy is then known to
    /// about 0.08).
    pub tiles_per_bin: usize,
    /// At most this many bins (default 16).
    pub max_bins: usize,
    /// The share of the fitting tiles whose distance lies within the out-of-distribution
    /// threshold (default 0.99: one in-distribution tile in a hundred is flagged).
    pub ood_quantile: f64,
    /// The central share of the fitting tiles' chroma and luma that the colour range spans
    /// (default 0.99).
    pub colour_share: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        Self {
            tiles_per_bin: 40,
            max_bins: 16,
            ood_quantile: 0.99,
            colour_share: 0.99,
        }
    }
}

/// The confidence of a tile out of distribution (farther from every reference than the
/// fitting tiles, or of a colour outside theirs): the network has seen nothing like it, so
/// every class is as likely.
pub const OOD_CONFIDENCE: f32 = 1.0 / VegetationClass::COUNT as f32;

/// A monotone map from the distance `d` to the nearest reference to the probability that
/// the nearest class is right, and the out-of-distribution distance.
///
/// The map is the isotonic (non-increasing) regression of "classified right" on `d` over
/// bins of equal counts, linear between the bins' mean distances and flat beyond them. A
/// distance above [`Calibration::ood_distance`], or a colour outside
/// [`Calibration::colour_range`], gets at most [`OOD_CONFIDENCE`].
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    knots: Vec<(f32, f32)>,
    ood_distance: f32,
    colour: Option<ColourRange>,
}

impl Calibration {
    /// Fits the map on `(distance, classified right)` of labelled tiles.
    ///
    /// # Errors
    /// [`ClassifyError::Calibration`] for fewer than two tiles, a distance that is not in
    /// `[0, 1]`, or a config with no bins or a quantile outside `(0, 1]`.
    ///
    /// # Examples
    /// ```
    /// use vern_classify::{Calibration, CalibrationConfig};
    /// // Near tiles right 9 times in 10, far ones 1 in 2.
    /// let tiles: Vec<(f32, bool)> = (0..400)
    ///     .map(|i| if i < 200 { (0.1, i % 10 != 0) } else { (0.5, i % 2 == 0) })
    ///     .collect();
    /// let cal = Calibration::fit(&tiles, CalibrationConfig::default())?;
    /// assert!((cal.confidence(0.1, None) - 0.9).abs() < 0.02);
    /// assert!((cal.confidence(0.5, None) - 0.5).abs() < 0.02);
    /// assert!(cal.confidence(0.9, None) <= 0.25); // beyond every fitting tile
    /// # Ok::<(), vern_classify::ClassifyError>(())
    /// ```
    pub fn fit(tiles: &[(f32, bool)], config: CalibrationConfig) -> Result<Self> {
        let bad = |s: String| Err(ClassifyError::Calibration(s));
        if tiles.len() < 2 {
            return bad(format!(
                "{} labelled tiles: the fit needs at least two",
                tiles.len()
            ));
        }
        if config.tiles_per_bin == 0 || config.max_bins == 0 {
            return bad("tiles_per_bin and max_bins must be at least 1".into());
        }
        if !(config.ood_quantile > 0.0 && config.ood_quantile <= 1.0) {
            return bad(format!(
                "ood_quantile {} is not in (0, 1]",
                config.ood_quantile
            ));
        }
        if let Some((d, _)) = tiles.iter().find(|(d, _)| !(0.0..=1.0).contains(d)) {
            return bad(format!("distance {d} is not in [0, 1]"));
        }
        let mut sorted = tiles.to_vec();
        sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = sorted.len();
        let bins = (n / config.tiles_per_bin).clamp(1, config.max_bins);
        // (sum of d, right, count) a block; blocks merge while accuracy would rise with d.
        let mut blocks: Vec<(f64, f64, f64)> = Vec::with_capacity(bins);
        for b in 0..bins {
            let part = &sorted[b * n / bins..(b + 1) * n / bins];
            let sum_d: f64 = part.iter().map(|t| t.0 as f64).sum();
            let right = part.iter().filter(|t| t.1).count() as f64;
            blocks.push((sum_d, right, part.len() as f64));
            while blocks.len() >= 2 {
                let k = blocks.len();
                let (a, z) = (blocks[k - 2], blocks[k - 1]);
                if a.1 / a.2 >= z.1 / z.2 {
                    break;
                }
                blocks.truncate(k - 2);
                blocks.push((a.0 + z.0, a.1 + z.1, a.2 + z.2));
            }
        }
        // Laplace's rule keeps a confidence off exactly 0 and 1; as it weighs blocks of
        // other sizes differently, the running minimum keeps the map from rising.
        let mut floor = f32::INFINITY;
        let knots = blocks
            .iter()
            .map(|&(sd, r, c)| {
                floor = floor.min(((r + 1.0) / (c + 2.0)) as f32);
                ((sd / c) as f32, floor)
            })
            .collect();
        let q = ((config.ood_quantile * n as f64).ceil() as usize).clamp(1, n);
        Ok(Self {
            knots,
            ood_distance: sorted[q - 1].0,
            colour: None,
        })
    }

    /// The same calibration with a colour range (`None`: colour is not checked).
    pub fn with_colour_range(mut self, range: Option<ColourRange>) -> Self {
        self.colour = range;
        self
    }

    /// The colour range of the fitting tiles, if it was fitted.
    pub fn colour_range(&self) -> Option<ColourRange> {
        self.colour
    }

    /// A calibration from its knots `(distance, confidence)` (distances rising, confidences
    /// not rising, both in `[0, 1]`) and its out-of-distribution distance.
    ///
    /// # Errors
    /// [`ClassifyError::Calibration`] naming the knot that breaks a rule.
    pub fn new(knots: Vec<(f32, f32)>, ood_distance: f32) -> Result<Self> {
        let bad = |s: String| Err(ClassifyError::Calibration(s));
        if knots.is_empty() {
            return bad("no knots".into());
        }
        for (i, &(d, c)) in knots.iter().enumerate() {
            if !(0.0..=1.0).contains(&d) || !(0.0..=1.0).contains(&c) {
                return bad(format!("knot {i} ({d}, {c}) is not in [0, 1] x [0, 1]"));
            }
            if i > 0 && (d < knots[i - 1].0 || c > knots[i - 1].1) {
                return bad(format!(
                    "knot {i} ({d}, {c}): distances must rise and confidences must not"
                ));
            }
        }
        if !(0.0..=1.0).contains(&ood_distance) {
            return bad(format!("ood_distance {ood_distance} is not in [0, 1]"));
        }
        Ok(Self {
            knots,
            ood_distance,
            colour: None,
        })
    }

    /// The knots `(mean distance of a block, its confidence)`.
    pub fn knots(&self) -> &[(f32, f32)] {
        &self.knots
    }

    /// The distance beyond which a tile is out of distribution.
    pub fn ood_distance(&self) -> f32 {
        self.ood_distance
    }

    /// `true` when a tile at distance `d` is farther from every reference than the fitting
    /// tiles were (NaN counts as far), or its colour (where given, and where the
    /// calibration has a colour range) lies outside theirs.
    pub fn is_out_of_distribution(&self, d: f32, colour: Option<TileColour>) -> bool {
        let unlike = matches!((self.colour, colour), (Some(r), Some(c)) if !r.contains(c));
        d.is_nan() || d > self.ood_distance || unlike
    }

    /// The confidence of a tile at distance `d` (of colour `colour`, where known), in
    /// `[0, 1]`, never rising with `d`.
    pub fn confidence(&self, d: f32, colour: Option<TileColour>) -> f32 {
        let c = self.map(d);
        if self.is_out_of_distribution(d, colour) {
            c.min(OOD_CONFIDENCE)
        } else {
            c
        }
    }

    /// The monotone map alone, without the out-of-distribution cap.
    fn map(&self, d: f32) -> f32 {
        let k = &self.knots;
        let (first, last) = (k[0], k[k.len() - 1]);
        if d.is_nan() || d >= last.0 {
            return last.1;
        }
        if d <= first.0 {
            return first.1;
        }
        let i = k.partition_point(|&(kd, _)| kd <= d);
        let ((d0, c0), (d1, c1)) = (k[i - 1], k[i]);
        if d1 <= d0 {
            return c1;
        }
        c0 + (c1 - c0) * (d - d0) / (d1 - d0)
    }

    /// The calibration as `classifier.json` holds it: `knots` as `[distance,
    /// confidence]`, `ood_distance`, and `colour` (`chroma` and `luma`, each `[lowest,
    /// highest]`) where it has a colour range.
    pub fn to_json(&self) -> Value {
        serde_json::to_value(CalibrationSpec::from(self)).unwrap_or(Value::Null)
    }

    /// The calibration in `v` (as [`Calibration::to_json`] writes it).
    ///
    /// # Errors
    /// [`ClassifyError::Calibration`] for a missing field, a field of the wrong type, a
    /// field this crate does not know (named), or a rule [`Calibration::new`] checks.
    pub fn from_json(v: &Value) -> Result<Self> {
        let spec: CalibrationSpec =
            crate::spec::from_value(v.clone()).map_err(ClassifyError::Calibration)?;
        spec.calibration()
    }
}

/// One bin of a reliability diagram.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReliabilityBin {
    /// Tiles whose confidence fell in the bin.
    pub count: usize,
    /// Their mean confidence.
    pub confidence: f64,
    /// The share of them classified right.
    pub accuracy: f64,
}

/// How well confidences match accuracy over a labelled set: equal-width confidence bins and
/// the expected calibration error (the count-weighted mean of `|accuracy - confidence|`).
#[derive(Clone, Debug, PartialEq)]
pub struct Reliability {
    /// The bins, `[k / n, (k + 1) / n)` for `k` in `0..n` (the last one closed).
    pub bins: Vec<ReliabilityBin>,
    /// The expected calibration error, in `[0, 1]`.
    pub ece: f64,
    /// Tiles.
    pub count: usize,
    /// The share classified right.
    pub accuracy: f64,
    /// The mean confidence.
    pub confidence: f64,
}

impl Reliability {
    /// The reliability of `(confidence, classified right)` pairs in `bins` bins (at least 1);
    /// confidences are clamped to `[0, 1]`, NaN counts as 0.
    ///
    /// # Examples
    /// ```
    /// use vern_classify::Reliability;
    /// // Sure and right, or unsure and right half the time: calibrated.
    /// let tiles = [(1.0, true), (1.0, true), (0.5, true), (0.5, false)];
    /// assert_eq!(Reliability::of(&tiles, 10).ece, 0.0);
    /// ```
    pub fn of(tiles: &[(f32, bool)], bins: usize) -> Self {
        let nb = bins.max(1);
        let mut acc = vec![(0.0f64, 0usize, 0usize); nb];
        for &(c, right) in tiles {
            let c = if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) } as f64;
            let b = ((c * nb as f64) as usize).min(nb - 1);
            acc[b].0 += c;
            acc[b].1 += right as usize;
            acc[b].2 += 1;
        }
        let n = tiles.len();
        let bins: Vec<ReliabilityBin> = acc
            .iter()
            .map(|&(sc, r, k)| ReliabilityBin {
                count: k,
                confidence: if k > 0 { sc / k as f64 } else { 0.0 },
                accuracy: if k > 0 { r as f64 / k as f64 } else { 0.0 },
            })
            .collect();
        let share = |k: usize| if n > 0 { k as f64 / n as f64 } else { 0.0 };
        Self {
            ece: bins
                .iter()
                .map(|b| share(b.count) * (b.accuracy - b.confidence).abs())
                .sum(),
            count: n,
            accuracy: share(tiles.iter().filter(|t| t.1).count()),
            confidence: bins.iter().map(|b| share(b.count) * b.confidence).sum(),
            bins,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_map_never_rises_and_stays_in_the_unit_interval() {
        // Right with probability 1 - d, with noise that makes raw bins rise now and then.
        let mut rng = crate::rng::Rng::new(5);
        let tiles: Vec<(f32, bool)> = (0..2000)
            .map(|_| {
                let d = rng.next_f64() as f32;
                (d, rng.next_f64() as f32 > d)
            })
            .collect();
        let cal = Calibration::fit(&tiles, CalibrationConfig::default()).unwrap();
        let mut last = f32::INFINITY;
        for i in 0..=100 {
            let c = cal.confidence(i as f32 / 100.0, None);
            assert!(
                (0.0..=1.0).contains(&c) && c <= last + 1e-6,
                "{i}: {c} after {last}"
            );
            last = c;
        }
        // Calibrated on its own tiles to within the bins' sampling noise (about 0.03 for
        // 200 tiles a bin), and close to 1 - d.
        let rel = Reliability::of(
            &tiles
                .iter()
                .map(|&(d, r)| (cal.confidence(d, None), r))
                .collect::<Vec<_>>(),
            10,
        );
        assert!(rel.ece < 0.05, "{}", rel.ece);
        assert!(
            (cal.confidence(0.3, None) - 0.7).abs() < 0.1,
            "{:?}",
            cal.knots()
        );
        // The 99th percentile of uniform distances.
        assert!((cal.ood_distance() - 0.99).abs() < 0.01);
        assert!(cal.confidence(0.995, None) <= OOD_CONFIDENCE);
    }

    #[test]
    fn tile_colours_and_their_range() {
        let s = 4;
        // A grey tile and a pure green one, as preprocessing writes them.
        let tile = |rgb: [f32; 3]| -> Vec<f32> {
            (0..3)
                .flat_map(|c| {
                    std::iter::repeat_n((rgb[c] - IMAGENET_MEAN[c]) / IMAGENET_STD[c], s * s)
                })
                .collect()
        };
        let grey = TileColour::of_preprocessed(&tile([0.5, 0.5, 0.5]), s).unwrap();
        assert!(
            grey.chroma.abs() < 1e-5 && (grey.luma - 0.5).abs() < 1e-5,
            "{grey:?}"
        );
        let green = TileColour::of_preprocessed(&tile([0.0, 1.0, 0.0]), s).unwrap();
        assert!((green.chroma - 1.0).abs() < 1e-5 && (green.luma - 0.587).abs() < 1e-5);
        assert!(TileColour::of_preprocessed(&[0.0; 5], s).is_none());
        let colours: Vec<TileColour> = (0..=200)
            .map(|k| TileColour {
                chroma: k as f32 / 1000.0,
                luma: 0.3,
            })
            .collect();
        // 201 values: half a percent is one value at each end.
        let r = ColourRange::fit(&colours, 0.99).unwrap();
        assert_eq!((r.chroma.0, r.chroma.1), (0.001, 0.199));
        let r = ColourRange::fit(&colours, 0.9).unwrap();
        assert_eq!((r.chroma.0, r.chroma.1), (0.01, 0.19));
        assert!(
            !r.contains(grey)
                && r.contains(TileColour {
                    chroma: 0.1,
                    luma: 0.3
                })
        );
        assert!(ColourRange::fit(&[], 0.99).is_none());
    }

    #[test]
    fn an_uncalibrated_confidence_has_a_large_error() {
        // Said 0.95, right half the time.
        let tiles: Vec<(f32, bool)> = (0..100).map(|k| (0.95, k % 2 == 0)).collect();
        let rel = Reliability::of(&tiles, 10);
        assert!((rel.ece - 0.45).abs() < 1e-6, "{}", rel.ece);
        assert_eq!(rel.bins[9].count, 100);
        assert_eq!(rel.accuracy, 0.5);
    }

    #[test]
    fn it_round_trips_through_json_and_refuses_bad_knots() {
        let range = ColourRange {
            chroma: (0.02, 0.3),
            luma: (0.05, 0.6),
        };
        let cal = Calibration::new(vec![(0.1, 0.9), (0.4, 0.5)], 0.6)
            .unwrap()
            .with_colour_range(Some(range));
        assert_eq!(Calibration::from_json(&cal.to_json()).unwrap(), cal);
        assert!((cal.confidence(0.25, None) - 0.7).abs() < 1e-6);
        assert_eq!(cal.confidence(0.0, None), 0.9);
        assert_eq!(cal.confidence(0.55, None), 0.5);
        assert!(cal.is_out_of_distribution(f32::NAN, None));
        // A grey tile is unlike every fitting tile, a green one is not.
        let grey = TileColour {
            chroma: 0.0,
            luma: 0.45,
        };
        let green = TileColour {
            chroma: 0.12,
            luma: 0.3,
        };
        assert_eq!(cal.confidence(0.1, Some(grey)), OOD_CONFIDENCE);
        assert_eq!(cal.confidence(0.1, Some(green)), 0.9);
        for (knots, ood) in [
            (vec![], 0.5),
            (vec![(0.1, 0.5), (0.4, 0.9)], 0.5),
            (vec![(0.4, 0.9), (0.1, 0.5)], 0.5),
            (vec![(0.1, 1.5)], 0.5),
            (vec![(0.1, 0.5)], f32::NAN),
        ] {
            assert!(Calibration::new(knots.clone(), ood).is_err(), "{knots:?}");
        }
        assert!(Calibration::from_json(&json!({"knots": [[0.1]], "ood_distance": 0.3})).is_err());
        assert!(Calibration::fit(&[(0.1, true)], CalibrationConfig::default()).is_err());
        assert!(
            Calibration::fit(&[(0.1, true), (1.5, false)], CalibrationConfig::default()).is_err()
        );
    }
}
