//! Adaptation from experience: the references extended with tiles the robot's legs
//! labelled, the calibration refitted on others held out, and the way back to the classifier
//! as it was built.

use candle_core::Tensor;
use vern_core::{ExperiencedTile, VegetationClass};

use crate::calibrate::{Calibration, CalibrationConfig, ColourRange, TileColour};
use crate::classifier::{ReferenceSet, VegetationClassifier};
use crate::error::{ClassifyError, Result};
use crate::spec::{AdaptationSpec, CalibrationSpec};

/// Held-out experienced tiles needed to refit the calibration: one bin's worth of
/// [`CalibrationConfig`]'s default, so the refitted map rests on at least one well-counted
/// bin. With fewer, the calibration the classifier was built with stays.
pub const ADAPT_MIN_HELD_OUT: usize = 40;

/// How much farther than its distance an experienced reference counts, by default
/// ([`VegetationClassifier::set_experience_margin`]): a label from the robot's legs is
/// evidence, not truth, so a tile goes to an experienced reference's class only when that
/// reference is nearer than every reference the classifier was built with by this much.
pub const DEFAULT_EXPERIENCE_MARGIN: f32 = 0.05;

/// How far an experienced embedding's length may be from 1 (f32 rounding).
const UNIT_TOLERANCE: f32 = 1e-3;

/// What an adapted classifier was built with.
#[derive(Clone, Debug)]
pub(crate) struct Adaptation {
    refs: ReferenceSet,
    calibration: Option<Calibration>,
    held_out: usize,
    margin: f32,
}

impl Adaptation {
    /// Its record in `classifier.json`.
    pub(crate) fn spec(&self) -> AdaptationSpec {
        AdaptationSpec {
            original_references: self.refs.labels.len(),
            original_calibration: self.calibration.as_ref().map(CalibrationSpec::from),
            held_out: self.held_out,
            margin: self.margin,
        }
    }

    /// The adaptation of a loaded classifier whose references are `refs`.
    pub(crate) fn from_spec(spec: &AdaptationSpec, refs: &ReferenceSet) -> Result<Self> {
        let n = spec.original_references;
        if n > refs.labels.len() {
            return Err(ClassifyError::References(format!(
                "{n} original references of {}",
                refs.labels.len()
            )));
        }
        let mut original =
            ReferenceSet::new(refs.embeddings.narrow(0, 0, n)?, refs.labels[..n].to_vec())?;
        if !refs.sources.is_empty() {
            original = original.with_sources(refs.sources[..n].to_vec())?;
        }
        let calibration = spec
            .original_calibration
            .as_ref()
            .map(CalibrationSpec::calibration)
            .transpose()?;
        Ok(Self {
            refs: original,
            calibration,
            held_out: spec.held_out,
            margin: spec.margin,
        })
    }
}

/// What an adapted classifier holds beside what it was built with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AdaptationSummary {
    /// References it was built with (all kept).
    pub original_references: usize,
    /// References from experience, by class in [`VegetationClass::ALL`]'s order.
    pub experienced: [usize; VegetationClass::COUNT],
    /// Experienced tiles the calibration was last judged on.
    pub held_out: usize,
}

/// The feature rows of classified tiles: each unit embedding, then the tile's mean chroma and
/// luma (NaN where its colour is unknown).
pub(crate) fn features_into(
    embeddings: &Tensor,
    colours: &[Option<TileColour>],
    out: &mut Vec<f32>,
) -> Result<()> {
    let rows = embeddings.to_vec2::<f32>()?;
    out.clear();
    for (i, row) in rows.iter().enumerate() {
        out.extend_from_slice(row);
        let c = colours.get(i).copied().flatten();
        out.push(c.map_or(f32::NAN, |c| c.chroma));
        out.push(c.map_or(f32::NAN, |c| c.luma));
    }
    Ok(())
}

/// The range spanning both.
fn union(a: ColourRange, b: ColourRange) -> ColourRange {
    let span = |x: (f32, f32), y: (f32, f32)| (x.0.min(y.0), x.1.max(y.1));
    ColourRange {
        chroma: span(a.chroma, b.chroma),
        luma: span(a.luma, b.luma),
    }
}

impl VegetationClassifier {
    /// Floats in a row of [`TileClassifier::features`](vern_core::TileClassifier::features):
    /// the embedding's dimension, then the tile's chroma and luma.
    pub fn feature_dim(&self) -> usize {
        self.net().config().dim + 2
    }

    /// Adapts to experienced tiles (rows of
    /// [`TileClassifier::features`](vern_core::TileClassifier::features) with the class the
    /// robot's legs gave them): the references become the ones the classifier was built with
    /// followed by `references`, and, given at least [`ADAPT_MIN_HELD_OUT`] `held_out` tiles,
    /// the calibration is refitted on how often those are classified right. The refitted
    /// calibration's out-of-distribution distance and colour range are never narrower than
    /// the original's: experience covers the ground the robot walked, not every class. Each
    /// call replaces the last one's experience. An experienced bush or tree teaches its
    /// class; experienced grass teaches that a tile like it is grass, of the kind the
    /// classifier's own references find nearer ([`ReferenceSet::distances`]).
    ///
    /// [`ReferenceSet::distances`]: crate::ReferenceSet::distances
    ///
    /// # Errors
    /// [`ClassifyError::References`] for a row of another length than
    /// [`VegetationClassifier::feature_dim`], or whose embedding is not a finite unit vector;
    /// candle's otherwise. The classifier is unchanged on an error.
    ///
    /// # Examples
    /// ```no_run
    /// use vern_classify::{VegetationClassifier, candle_core::Device};
    /// use vern_core::{ExperiencedTile, VegetationClass};
    /// let mut c = VegetationClassifier::load("weights/vern-small", &Device::Cpu)?;
    /// let mut row = vec![0.0; c.feature_dim()];
    /// row[0] = 1.0; // a unit embedding, then chroma and luma
    /// row[c.feature_dim() - 2..].copy_from_slice(&[0.1, 0.3]);
    /// let grass = ExperiencedTile { features: &row, class: VegetationClass::SparseGrass };
    /// let built = c.references().labels().len();
    /// c.adapt(&[grass], &[])?;
    /// assert_eq!(c.references().labels().len(), built + 1);
    /// c.reset_adaptation();
    /// assert_eq!(c.references().labels().len(), built);
    /// # Ok::<(), vern_classify::ClassifyError>(())
    /// ```
    pub fn adapt(
        &mut self,
        references: &[ExperiencedTile<'_>],
        held_out: &[ExperiencedTile<'_>],
    ) -> Result<AdaptationSummary> {
        let dim = self.net().config().dim;
        let width = self.feature_dim();
        for (what, tiles) in [("reference", references), ("held-out", held_out)] {
            for (i, t) in tiles.iter().enumerate() {
                check_row(t.features, dim, width).map_err(|e| {
                    ClassifyError::References(format!("experienced {what} {i}: {e}"))
                })?;
            }
        }
        let (base_refs, base_cal) = match &self.adaptation {
            Some(a) => (&a.refs, a.calibration.as_ref()),
            None => (&self.refs, self.calibration.as_ref()),
        };
        let device = base_refs.embeddings.device().clone();
        let embedding = |tiles: &[ExperiencedTile<'_>]| -> Result<Tensor> {
            let flat: Vec<f32> = tiles
                .iter()
                .flat_map(|t| t.features[..dim].iter().copied())
                .collect();
            Ok(Tensor::from_vec(flat, (tiles.len(), dim), &device)?)
        };
        let refs = if references.is_empty() {
            base_refs.clone()
        } else {
            let all = Tensor::cat(&[&base_refs.embeddings, &embedding(references)?], 0)?;
            let mut labels = base_refs.labels.clone();
            labels.extend(references.iter().map(|t| t.class));
            let mut set = ReferenceSet::new(all, labels)?;
            set.experienced = Some((base_refs.labels.len(), self.experience_margin));
            if base_refs.sources.is_empty() {
                set
            } else {
                let mut sources = base_refs.sources.clone();
                sources.extend((0..references.len()).map(|i| format!("experience/{i}")));
                set.with_sources(sources)?
            }
        };
        let calibration = if held_out.len() >= ADAPT_MIN_HELD_OUT {
            let near = refs.nearest(&embedding(held_out)?)?;
            let judged: Vec<(f32, bool)> = near
                .iter()
                .zip(held_out)
                .map(|(&(c, d), t)| (d, c == t.class))
                .collect();
            let config = CalibrationConfig::default();
            let fitted = Calibration::fit(&judged, config)?;
            let ood = base_cal.map_or(fitted.ood_distance(), |c| {
                c.ood_distance().max(fitted.ood_distance())
            });
            let colours: Vec<TileColour> = held_out
                .iter()
                .filter_map(|t| {
                    let (chroma, luma) = (t.features[dim], t.features[dim + 1]);
                    (chroma.is_finite() && luma.is_finite()).then_some(TileColour { chroma, luma })
                })
                .collect();
            // A calibration without colour bounds stays without them.
            let range = base_cal.and_then(Calibration::colour_range).map(|r| {
                ColourRange::fit(&colours, config.colour_share).map_or(r, |e| union(r, e))
            });
            Some(Calibration::new(fitted.knots().to_vec(), ood)?.with_colour_range(range))
        } else {
            base_cal.cloned()
        };
        if self.adaptation.is_none() {
            self.adaptation = Some(Box::new(Adaptation {
                refs: self.refs.clone(),
                calibration: self.calibration.clone(),
                held_out: 0,
                margin: self.experience_margin,
            }));
        }
        if let Some(a) = &mut self.adaptation {
            a.held_out = held_out.len();
            a.margin = self.experience_margin;
        }
        self.refs = refs;
        self.calibration = calibration;
        self.adaptation()
            .ok_or_else(|| ClassifyError::References("not adapted".into()))
    }

    /// Forgets every adaptation: the references and the calibration are again, bit for bit,
    /// the ones the classifier was built (or loaded unadapted) with.
    pub fn reset_adaptation(&mut self) {
        if let Some(a) = self.adaptation.take() {
            self.refs = a.refs;
            self.calibration = a.calibration;
        }
    }

    /// What the adaptation added, while the classifier is adapted.
    pub fn adaptation(&self) -> Option<AdaptationSummary> {
        let a = self.adaptation.as_ref()?;
        let n = a.refs.labels.len();
        let mut experienced = [0; VegetationClass::COUNT];
        for c in self.refs.labels.iter().skip(n) {
            experienced[c.index()] += 1;
        }
        Some(AdaptationSummary {
            original_references: n,
            experienced,
            held_out: a.held_out,
        })
    }

    /// How much farther an experienced reference counts than its distance
    /// ([`DEFAULT_EXPERIENCE_MARGIN`] unless set); it applies from the next
    /// [`VegetationClassifier::adapt`].
    pub fn experience_margin(&self) -> f32 {
        self.experience_margin
    }

    /// Sets [`VegetationClassifier::experience_margin`].
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] for a margin that is negative or not finite.
    pub fn set_experience_margin(&mut self, margin: f32) -> Result<()> {
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(ClassifyError::InvalidConfig(
                vern_core::ConfigViolation::new(
                    "experience_margin",
                    f64::from(margin),
                    "must be finite and >= 0",
                ),
            ));
        }
        self.experience_margin = margin;
        Ok(())
    }

    /// The references the classifier was built with (its references while unadapted).
    pub fn original_references(&self) -> &ReferenceSet {
        self.adaptation.as_ref().map_or(&self.refs, |a| &a.refs)
    }
}

/// Checks a row of features: `width` floats, the first `dim` a finite unit vector.
fn check_row(row: &[f32], dim: usize, width: usize) -> core::result::Result<(), String> {
    if row.len() != width {
        return Err(format!("{} floats, expected {width}", row.len()));
    }
    let e = &row[..dim];
    if let Some(v) = e.iter().find(|v| !v.is_finite()) {
        return Err(format!("its embedding holds {v}"));
    }
    let len = e.iter().map(|v| v * v).sum::<f32>().sqrt();
    if (len - 1.0).abs() > UNIT_TOLERANCE {
        return Err(format!("its embedding has length {len}, not 1"));
    }
    Ok(())
}
