//! Inference: cached reference embeddings, and the per-tile classification of the paper
//! (`V[i][j]`, the class, `d_i`, `kappa_i = exp(-alpha d_i)`), behind vern-core's
//! [`TileClassifier`] seam.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use rayon::prelude::*;
use serde_json::Value;
use vern_core::{RgbImageView, TileClassification, TileClassifier, TileGrid, VegetationClass};

use crate::adapt::Adaptation;
use crate::calibrate::{Calibration, CalibrationConfig, ColourRange, TileColour};
use crate::data::{ImageSet, preprocess_into};
use crate::embed::EmbeddingNet;
use crate::error::{ClassifyError, Result};
use crate::files::{Writes, weights_digest, write_atomic};
use crate::params::{ParamStore, check_values, read_safetensors, write_safetensors};
use crate::spec::{CalibrationSpec, ClassifierSpec};

/// Reference embeddings with their classes: several images a class, embedded once.
#[derive(Clone, Debug)]
pub struct ReferenceSet {
    pub(crate) embeddings: Tensor,
    pub(crate) labels: Vec<VegetationClass>,
    pub(crate) sources: Vec<String>,
    /// References from this index on came from experience, and count as this much farther.
    pub(crate) experienced: Option<(usize, f32)>,
}

impl ReferenceSet {
    /// A reference set of unit embeddings `[R, D]` and their `R` classes.
    ///
    /// # Errors
    /// [`ClassifyError::References`] when the counts differ, a class has no reference, or
    /// the tensor is not 2D.
    pub fn new(embeddings: Tensor, labels: Vec<VegetationClass>) -> Result<Self> {
        let dims = embeddings.dims();
        if dims.len() != 2 || dims[0] != labels.len() {
            return Err(ClassifyError::References(format!(
                "{} labels for embeddings of shape {dims:?}",
                labels.len()
            )));
        }
        for c in VegetationClass::ALL {
            if !labels.contains(&c) {
                return Err(ClassifyError::References(format!(
                    "no reference of class {c}"
                )));
            }
        }
        Ok(Self {
            embeddings,
            labels,
            sources: Vec::new(),
            experienced: None,
        })
    }

    /// The same set, with the image each reference came from (a file name, saved with the
    /// classifier so that a user can see which photos stand for a class).
    ///
    /// # Errors
    /// [`ClassifyError::References`] when the counts differ.
    pub fn with_sources(mut self, sources: Vec<String>) -> Result<Self> {
        if sources.len() != self.labels.len() {
            return Err(ClassifyError::References(format!(
                "{} sources for {} references",
                sources.len(),
                self.labels.len()
            )));
        }
        self.sources = sources;
        Ok(self)
    }

    /// Where each reference came from, if known (else empty).
    pub fn sources(&self) -> &[String] {
        &self.sources
    }

    /// The embeddings `[R, D]`.
    pub fn embeddings(&self) -> &Tensor {
        &self.embeddings
    }

    /// The classes.
    pub fn labels(&self) -> &[VegetationClass] {
        &self.labels
    }

    /// `V[i][j] = min over references r of class j of ||q_i - r|| / 2`, in `[0, 1]`, for unit
    /// queries `q` (`[T, D]`). A reference from experience ([`VegetationClassifier::adapt`])
    /// counts as its margin farther, and an experienced grass reference, sparse or dense,
    /// counts for the grass class the classifier's own references find nearer: the legs
    /// tell grass from a solid far better than sparse grass from dense.
    ///
    /// # Errors
    /// [`ClassifyError::References`] for queries of another dimension.
    pub fn distances(&self, queries: &Tensor) -> Result<Vec<[f32; VegetationClass::COUNT]>> {
        let (t, d) = queries.dims2()?;
        if d != self.embeddings.dim(1)? {
            return Err(ClassifyError::References(format!(
                "queries have {d} dimensions, references {}",
                self.embeddings.dim(1)?
            )));
        }
        // Unit vectors: ||q - r||^2 = 2 - 2 q.r.
        let cos = queries.matmul(&self.embeddings.t()?)?.to_vec2::<f32>()?;
        let mut out = vec![[f32::INFINITY; 4]; t];
        let (from, margin) = self.experienced.unwrap_or((usize::MAX, 0.0));
        let (sparse, dense) = (
            VegetationClass::SparseGrass.index(),
            VegetationClass::DenseGrass.index(),
        );
        for (row, o) in cos.iter().zip(out.iter_mut()) {
            // Experienced grass, of either kind, counts as grass; which grass, the
            // classifier's own references say.
            let mut grass = f32::INFINITY;
            for (k, (c, label)) in row.iter().zip(&self.labels).enumerate() {
                let dist = ((2.0 - 2.0 * c).max(0.0).sqrt() / 2.0).min(1.0);
                if k >= from && label.is_pliable() {
                    grass = grass.min((dist + margin).min(1.0));
                    continue;
                }
                let extra = if k >= from { margin } else { 0.0 };
                let slot = &mut o[label.index()];
                *slot = slot.min((dist + extra).min(1.0));
            }
            let own = if o[sparse] <= o[dense] { sparse } else { dense };
            o[own] = o[own].min(grass);
        }
        Ok(out)
    }

    /// The nearest class of each unit query (`[T, D]`) and its distance `d_i`.
    ///
    /// # Errors
    /// As [`ReferenceSet::distances`].
    pub fn nearest(&self, queries: &Tensor) -> Result<Vec<(VegetationClass, f32)>> {
        Ok(self
            .distances(queries)?
            .iter()
            .map(nearest_of_row)
            .collect())
    }
}

/// The class of least distance in a row of `V` (the first on ties), and that distance.
fn nearest_of_row(row: &[f32; VegetationClass::COUNT]) -> (VegetationClass, f32) {
    let (j, d) = row
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(j, d)| (j, *d))
        .unwrap_or((0, 1.0));
    (
        VegetationClass::from_index(j).unwrap_or(VegetationClass::SparseGrass),
        d,
    )
}

/// The vegetation classifier: an embedding network and its cached references.
///
/// Saved as two files in a folder: `classifier.safetensors` (the network's tensors under
/// torchvision's names, `embedding.*`, and `references.embeddings` / `references.labels`)
/// and `classifier.json` (architecture, width, dimension, input size, alpha, and where
/// present the calibration and the references' source files).
/// Cloning is cheap: the clone shares the network's tensors.
///
/// The confidence of a tile is its [`Calibration`]'s when it has one, else
/// `exp(-alpha d)` (folders written before calibration existed).
#[derive(Clone, Debug)]
pub struct VegetationClassifier {
    ps: ParamStore,
    net: EmbeddingNet,
    pub(crate) refs: ReferenceSet,
    alpha: f32,
    pub(crate) calibration: Option<Calibration>,
    buf: Vec<f32>,
    /// The last classified tiles' features ([`TileClassifier::features`]).
    features: Vec<f32>,
    /// What the classifier was built with, while it is adapted.
    pub(crate) adaptation: Option<Box<Adaptation>>,
    /// How much farther an experienced reference counts.
    pub(crate) experience_margin: f32,
}

/// The default confidence sharpness `alpha` of `kappa = exp(-alpha d)`.
pub const DEFAULT_ALPHA: f32 = 2.0;

impl VegetationClassifier {
    /// A classifier from a network, its tensors and references.
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] for an `alpha` that is not finite and positive.
    pub fn new(ps: ParamStore, net: EmbeddingNet, refs: ReferenceSet, alpha: f32) -> Result<Self> {
        crate::error::positive("alpha", alpha as f64)?;
        Ok(Self {
            ps,
            net,
            refs,
            alpha,
            calibration: None,
            buf: Vec::new(),
            features: Vec::new(),
            adaptation: None,
            experience_margin: crate::adapt::DEFAULT_EXPERIENCE_MARGIN,
        })
    }

    /// The calibration, if the classifier has one.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// Sets (or, with `None`, removes) the calibration.
    pub fn set_calibration(&mut self, calibration: Option<Calibration>) {
        self.calibration = calibration;
    }

    /// The confidence of a tile at distance `d` from its nearest reference, of colour
    /// `colour` where known: the calibration's, else `exp(-alpha d)`.
    pub fn confidence(&self, d: f32, colour: Option<TileColour>) -> f32 {
        match &self.calibration {
            Some(c) => c.confidence(d, colour),
            None => (-self.alpha * d).exp(),
        }
    }

    /// The classification of each image of `set` (evaluation mode, in batches of 32).
    ///
    /// # Errors
    /// [`ClassifyError::Input`] when the set's images are not of the network's input size;
    /// candle's otherwise.
    pub fn classify_set(&self, set: &ImageSet) -> Result<Vec<TileClassification>> {
        let near = self.nearest_of_set(set)?;
        let per = 3 * set.size * set.size;
        near.iter()
            .enumerate()
            .map(|(i, &(class, d))| {
                let colour = set
                    .pixels
                    .get(i * per..(i + 1) * per)
                    .and_then(|px| TileColour::of_preprocessed(px, set.size));
                let kappa = self.confidence(d, colour).clamp(0.0, 1.0);
                Ok(TileClassification::new(class, d, kappa)?)
            })
            .collect()
    }

    /// The nearest class and distance of each image of `set` (evaluation mode, in batches
    /// of 32).
    ///
    /// # Errors
    /// As [`VegetationClassifier::classify_set`].
    pub fn nearest_of_set(&self, set: &ImageSet) -> Result<Vec<(VegetationClass, f32)>> {
        self.check_size(set)?;
        let mut out = Vec::with_capacity(set.len());
        let idx: Vec<usize> = (0..set.len()).collect();
        for chunk in idx.chunks(32) {
            let x = set.batch(chunk, &[], self.ps.device())?;
            let net = &self.net;
            let e = rayon::scope(|_| net.embed(&x, false))?;
            out.extend(self.refs.nearest(&e)?);
        }
        Ok(out)
    }

    /// Replaces the references with the images of `set`, embedded by this classifier's
    /// network (which is left unchanged), each with its file name as its source: the
    /// few-shot way to teach a trained classifier what a field's classes look like.
    ///
    /// The calibration maps distances to the old references into confidences, so it is
    /// removed; fit a new one with [`VegetationClassifier::calibrate`] on labelled tiles
    /// that are not among the references. An adaptation ([`VegetationClassifier::adapt`]) is
    /// dropped with the old references.
    ///
    /// # Errors
    /// [`ClassifyError::References`] when `set` lacks a class, [`ClassifyError::Input`]
    /// when its images are not of the network's input size; candle's otherwise. On an error
    /// the classifier is unchanged.
    pub fn set_reference_images(&mut self, set: &ImageSet) -> Result<()> {
        self.check_size(set)?;
        let mut parts = Vec::new();
        let idx: Vec<usize> = (0..set.len()).collect();
        for chunk in idx.chunks(32) {
            let x = set.batch(chunk, &[], self.ps.device())?;
            let net = &self.net;
            parts.push(rayon::scope(|_| net.embed(&x, false))?);
        }
        if parts.is_empty() {
            return Err(ClassifyError::References(
                "no readable reference image".into(),
            ));
        }
        let sources = (0..set.len()).map(|i| set.file_name(i)).collect();
        self.refs = ReferenceSet::new(Tensor::cat(&parts, 0)?, set.labels.clone())?
            .with_sources(sources)?;
        self.calibration = None;
        self.adaptation = None;
        Ok(())
    }

    /// Adds the images of `set` to the references, embedded by the network, each with its
    /// file name as its source; the classifier's own references stay. A class may have no
    /// image in `set`. This teaches a trained classifier a field's look beside what it was
    /// built with, where [`VegetationClassifier::set_reference_images`] replaces it.
    ///
    /// The calibration is removed, as there, and any adaptation is dropped (the added
    /// references are the classifier's own from now on).
    ///
    /// # Errors
    /// [`ClassifyError::References`] when `set` is empty, [`ClassifyError::Input`] when its
    /// images are not of the network's input size; candle's otherwise. On an error the
    /// classifier is unchanged.
    ///
    pub fn add_reference_images(&mut self, set: &ImageSet) -> Result<()> {
        self.check_size(set)?;
        if set.is_empty() {
            return Err(ClassifyError::References("no image to add".into()));
        }
        let own = self.original_references().clone();
        let mut parts = vec![own.embeddings.clone()];
        let idx: Vec<usize> = (0..set.len()).collect();
        for chunk in idx.chunks(32) {
            let x = set.batch(chunk, &[], self.ps.device())?;
            let net = &self.net;
            parts.push(rayon::scope(|_| net.embed(&x, false))?);
        }
        let mut labels = own.labels.clone();
        labels.extend_from_slice(&set.labels);
        let mut sources = if own.sources.len() == own.labels.len() {
            own.sources.clone()
        } else {
            vec![String::new(); own.labels.len()]
        };
        sources.extend((0..set.len()).map(|i| set.file_name(i)));
        self.refs = ReferenceSet::new(Tensor::cat(&parts, 0)?, labels)?.with_sources(sources)?;
        self.calibration = None;
        self.adaptation = None;
        Ok(())
    }

    fn check_size(&self, set: &ImageSet) -> Result<()> {
        let s = self.net.config().input_size;
        if set.size != s {
            return Err(ClassifyError::Input(format!(
                "images of {} px for a network of {s} px",
                set.size
            )));
        }
        Ok(())
    }

    /// Fits the calibration on the labelled images of `set` (tiles the network did not
    /// train on), sets it and returns it.
    ///
    /// # Errors
    /// As [`VegetationClassifier::nearest_of_set`] and [`Calibration::fit`].
    pub fn calibrate(&mut self, set: &ImageSet, config: CalibrationConfig) -> Result<Calibration> {
        let tiles: Vec<(f32, bool)> = self
            .nearest_of_set(set)?
            .iter()
            .zip(&set.labels)
            .map(|(&(c, d), &t)| (d, c == t))
            .collect();
        let per = 3 * set.size * set.size;
        let colours: Vec<TileColour> = set
            .pixels
            .chunks_exact(per.max(1))
            .filter_map(|px| TileColour::of_preprocessed(px, set.size))
            .collect();
        let cal = Calibration::fit(&tiles, config)?
            .with_colour_range(ColourRange::fit(&colours, config.colour_share));
        self.calibration = Some(cal.clone());
        Ok(cal)
    }

    /// The network.
    pub fn net(&self) -> &EmbeddingNet {
        &self.net
    }

    /// The references.
    pub fn references(&self) -> &ReferenceSet {
        &self.refs
    }

    /// Sets `alpha`.
    ///
    /// # Errors
    /// As [`VegetationClassifier::new`].
    pub fn set_alpha(&mut self, alpha: f32) -> Result<()> {
        crate::error::positive("alpha", alpha as f64)?;
        self.alpha = alpha;
        Ok(())
    }

    /// Unit embeddings `[T, D]` of the tiles of `image` (evaluation mode).
    ///
    /// # Errors
    /// [`ClassifyError::Core`] for an image the grid cannot cut; candle's otherwise.
    pub fn embed_tiles(&mut self, image: RgbImageView<'_>, tiles: TileGrid) -> Result<Tensor> {
        let s = self.net.config().input_size;
        // Bounded by the config's checks (input_size <= 1024, <= 2^20 tiles); checked all
        // the same, as a size that multiplies.
        let per = s.checked_mul(s).and_then(|n| n.checked_mul(3));
        let Some((per, total)) = per.and_then(|per| Some((per, per.checked_mul(tiles.len())?)))
        else {
            return Err(ClassifyError::Input(format!(
                "{} tiles of {s} x {s} px do not fit in memory",
                tiles.len()
            )));
        };
        self.buf.resize(total, 0.0);
        let rects = (0..tiles.len())
            .map(|i| tiles.tile_rect(i, image.width(), image.height()))
            .collect::<Result<Vec<_>, _>>()?;
        // One tile a task: the resizing is a tenth of a frame's work on one thread.
        self.buf
            .par_chunks_mut(per)
            .zip(rects)
            .try_for_each(|(out, rect)| match rect {
                Some(rect) => preprocess_into(image, rect, s, out),
                None => Ok(()),
            })?;
        let x = Tensor::from_slice(&self.buf, (tiles.len(), 3, s, s), self.ps.device())?;
        let net = &self.net;
        rayon::scope(|_| net.embed(&x, false))
    }

    /// The classification of each tile: `v_i = argmin_j V[i][j]`, `d_i = V[i][v_i]`,
    /// `kappa_i` the confidence of `d_i` ([`VegetationClassifier::confidence`]).
    ///
    /// # Errors
    /// As [`VegetationClassifier::embed_tiles`].
    pub fn classify_tiles(
        &mut self,
        image: RgbImageView<'_>,
        tiles: TileGrid,
    ) -> Result<Vec<TileClassification>> {
        let e = self.embed_tiles(image, tiles)?;
        let s = self.net.config().input_size;
        let per = 3 * s * s;
        let colours: Vec<Option<TileColour>> = self
            .buf
            .par_chunks(per.max(1))
            .map(|px| TileColour::of_preprocessed(px, s))
            .collect();
        crate::adapt::features_into(&e, &colours, &mut self.features)?;
        self.refs
            .nearest(&e)?
            .into_iter()
            .enumerate()
            .map(|(i, (class, d))| {
                let colour = colours.get(i).copied().flatten();
                let kappa = self.confidence(d, colour).clamp(0.0, 1.0);
                Ok(TileClassification::new(class, d, kappa)?)
            })
            .collect()
    }

    /// Writes `classifier.safetensors` and `classifier.json` into `dir`.
    ///
    /// # Errors
    /// [`ClassifyError::Io`] or [`ClassifyError::WeightsFile`] when they cannot be written.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<()> {
        let dir = dir.as_ref();
        create_dir(dir)?;
        let mut map = self.ps.to_map()?;
        map.insert(
            "references.embeddings".into(),
            self.refs.embeddings.to_device(&Device::Cpu)?,
        );
        let labels: Vec<f32> = self.refs.labels.iter().map(|c| c.index() as f32).collect();
        let n = labels.len();
        map.insert(
            "references.labels".into(),
            Tensor::from_vec(labels, n, &Device::Cpu)?,
        );
        // The weights first, then the metadata that names their digest: each file whole or
        // absent, and a classifier.json beside weights it was not written with is refused.
        let wpath = dir.join("classifier.safetensors");
        let mut writes = Writes::all();
        write_atomic(&wpath, &mut writes, |p| write_safetensors(p, &map))?;
        let bytes = std::fs::read(&wpath).map_err(|source| ClassifyError::Io {
            path: wpath.clone(),
            source,
        })?;
        let mut spec = ClassifierSpec::new(self.net.config(), self.alpha);
        spec.calibration = self.calibration.as_ref().map(CalibrationSpec::from);
        spec.reference_files = (!self.refs.sources.is_empty()).then(|| self.refs.sources.clone());
        spec.weights_digest = Some(weights_digest(&bytes));
        spec.adaptation = self.adaptation.as_ref().map(|a| a.spec());
        let meta = serde_json::to_value(&spec).map_err(|e| ClassifyError::Checkpoint {
            path: dir.join("classifier.json"),
            reason: e.to_string(),
        })?;
        write_atomic(&dir.join("classifier.json"), &mut writes, |p| {
            write_json(p, &meta)
        })?;
        Ok(())
    }

    /// Loads a classifier saved by [`VegetationClassifier::save`] onto `device`, refusing a
    /// folder whose weights could not classify truly: every tensor is checked before the
    /// network is built from it.
    ///
    /// # Errors
    /// [`ClassifyError::Checkpoint`] for a missing or malformed `classifier.json` (a field
    /// this crate does not know or of the wrong type, named with its path, an unknown
    /// format, arch, `dim` or `input_size` out of bounds, a calibration whose knots break its
    /// rules, reference file names that do not match the references);
    /// [`ClassifyError::InvalidConfig`] for a `dim`, `input_size`, width or `alpha` out of
    /// bounds; the weights' errors: [`ClassifyError::WeightsFile`] (unreadable, or over
    /// [`MAX_WEIGHTS_BYTES`](crate::MAX_WEIGHTS_BYTES)), [`ClassifyError::MissingTensor`],
    /// [`ClassifyError::ShapeMismatch`] (the references' dimension included), and
    /// [`ClassifyError::BadTensorValue`] for a value that is not finite, a negative running
    /// variance, a reference that is not a unit vector or a label that is not a class index;
    /// [`ClassifyError::References`] for a reference set that lacks a class.
    ///
    /// # Examples
    /// A folder whose references were overwritten with NaN is refused, naming the tensor:
    /// ```no_run
    /// use vern_classify::{ClassifyError, VegetationClassifier, candle_core::Device};
    /// match VegetationClassifier::load("poisoned", &Device::Cpu) {
    ///     Err(ClassifyError::BadTensorValue { name, .. }) => assert_eq!(name, "references.embeddings"),
    ///     other => panic!("{other:?}"),
    /// }
    /// ```
    pub fn load(dir: impl AsRef<Path>, device: &Device) -> Result<Self> {
        let dir = dir.as_ref();
        let jpath = dir.join("classifier.json");
        let meta = read_json(&jpath)?;
        let wpath = dir.join("classifier.safetensors");
        if meta.get("weights_digest").is_some() {
            // Read once more for the digest; the size is checked as the weights are read.
            let tensors = read_safetensors(&wpath, device)?;
            let bytes = std::fs::read(&wpath).map_err(|source| ClassifyError::Io {
                path: wpath.clone(),
                source,
            })?;
            check_digest(&jpath, &meta, &bytes)?;
            return Self::from_loaded(&jpath, &meta, tensors, device);
        }
        let tensors = read_safetensors(&wpath, device)?;
        Self::from_loaded(&jpath, &meta, tensors, device)
    }

    /// As [`VegetationClassifier::load`], from the two files' bytes (weights embedded in a
    /// binary, or received over a network); errors name the files as `classifier.json` and
    /// `classifier.safetensors`.
    ///
    /// # Errors
    /// As [`VegetationClassifier::load`].
    pub fn from_bytes(meta_json: &[u8], weights: &[u8], device: &Device) -> Result<Self> {
        let jpath = PathBuf::from("classifier.json");
        let wpath = PathBuf::from("classifier.safetensors");
        let bad = |reason: String| ClassifyError::Checkpoint {
            path: jpath.clone(),
            reason,
        };
        if meta_json.len() as u64 > MAX_JSON_BYTES {
            return Err(bad(format!("more than {MAX_JSON_BYTES} bytes")));
        }
        let meta: Value = serde_json::from_slice(meta_json).map_err(|e| bad(e.to_string()))?;
        if weights.len() as u64 > crate::MAX_WEIGHTS_BYTES {
            return Err(ClassifyError::WeightsFile {
                path: wpath,
                reason: format!(
                    "{} bytes, more than the {} a weights file may hold",
                    weights.len(),
                    crate::MAX_WEIGHTS_BYTES
                ),
            });
        }
        check_digest(&jpath, &meta, weights)?;
        let tensors = candle_core::safetensors::load_buffer(weights, device).map_err(|e| {
            ClassifyError::WeightsFile {
                path: wpath,
                reason: e.to_string(),
            }
        })?;
        Self::from_loaded(&jpath, &meta, tensors, device)
    }

    /// The checks and the construction of [`VegetationClassifier::load`], on a read folder.
    fn from_loaded(
        jpath: &Path,
        meta: &Value,
        tensors: HashMap<String, Tensor>,
        device: &Device,
    ) -> Result<Self> {
        let bad = |reason: String| ClassifyError::Checkpoint {
            path: jpath.to_owned(),
            reason,
        };
        let spec: ClassifierSpec = crate::spec::from_value(meta.clone()).map_err(bad)?;
        match spec.format {
            None | Some(1 | 2) => {}
            Some(v) => {
                return Err(bad(format!(
                    "format: this crate reads formats 1 and 2, got {v}"
                )));
            }
        }
        let config = spec.embedding().map_err(bad)?;
        config.validate()?;
        let alpha = spec.alpha.unwrap_or(DEFAULT_ALPHA);
        crate::error::positive("alpha", alpha as f64)?;
        let calibration = match &spec.calibration {
            None => None,
            Some(c) => Some(c.calibration().map_err(|e| bad(e.to_string()))?),
        };
        check_values(&tensors)?;
        let mut refs = references_from(&tensors, config.dim)?;
        if let Some(files) = spec.reference_files {
            refs = refs
                .with_sources(files)
                .map_err(|e| bad(format!("reference_files: {e}")))?;
        }
        let ps = ParamStore::from_tensors(device, tensors);
        let net = EmbeddingNet::new(config, ps.var_builder());
        let failure = ps.end_load();
        let net = match (net, failure) {
            (_, Some(f)) => return Err(f),
            (net, None) => net?,
        };
        let adaptation = match &spec.adaptation {
            None => None,
            Some(a) => Some(Box::new(
                Adaptation::from_spec(a, &refs).map_err(|e| bad(format!("adaptation: {e}")))?,
            )),
        };
        let mut refs = refs;
        if let Some(a) = &spec.adaptation {
            refs.experienced = Some((a.original_references, a.margin));
        }
        let mut c = Self::new(ps, net, refs, alpha)?;
        c.calibration = calibration;
        c.adaptation = adaptation;
        if let Some(a) = &spec.adaptation {
            c.experience_margin = a.margin;
        }
        Ok(c)
    }
}

/// Largest distance of a reference embedding's length from 1: they are saved unit vectors, so
/// this allows f32 rounding and nothing more.
const UNIT_TOLERANCE: f32 = 1e-3;

/// The reference set of a weights file: `references.embeddings` `[R, dim]` of unit rows, and
/// `references.labels` `[R]` of class indices.
fn references_from(tensors: &HashMap<String, Tensor>, dim: usize) -> Result<ReferenceSet> {
    const EMB: &str = "references.embeddings";
    const LAB: &str = "references.labels";
    let emb = tensors
        .get(EMB)
        .ok_or_else(|| ClassifyError::MissingTensor {
            name: EMB.into(),
            expected: vec![VegetationClass::COUNT, dim],
        })?;
    let n = emb.dims().first().copied().unwrap_or(0);
    if emb.dims().len() != 2 || emb.dims()[1] != dim {
        return Err(ClassifyError::ShapeMismatch {
            name: EMB.into(),
            expected: vec![n, dim],
            got: emb.dims().to_vec(),
        });
    }
    let emb = emb.to_dtype(DType::F32)?;
    for (row, r) in emb.to_vec2::<f32>()?.iter().enumerate() {
        let len = r.iter().map(|v| v * v).sum::<f32>().sqrt();
        // Finite values (checked first) give a finite or infinite length, never NaN.
        if (len - 1.0).abs() > UNIT_TOLERANCE {
            return Err(ClassifyError::BadTensorValue {
                name: EMB.into(),
                index: row,
                value: len,
                reason: "a reference must be a unit vector (its length is the value)",
            });
        }
    }
    let labels = tensors
        .get(LAB)
        .ok_or_else(|| ClassifyError::MissingTensor {
            name: LAB.into(),
            expected: vec![n],
        })?;
    if labels.dims() != [n] {
        return Err(ClassifyError::ShapeMismatch {
            name: LAB.into(),
            expected: vec![n],
            got: labels.dims().to_vec(),
        });
    }
    let labels = labels
        .to_dtype(DType::F32)?
        .to_vec1::<f32>()?
        .into_iter()
        .enumerate()
        .map(|(index, v)| {
            let class = (v.fract() == 0.0 && v >= 0.0)
                .then(|| VegetationClass::from_index(v as usize))
                .flatten();
            class.ok_or(ClassifyError::BadTensorValue {
                name: LAB.into(),
                index,
                value: v,
                reason: "a label must be a class index, 0 to 3",
            })
        })
        .collect::<Result<Vec<_>>>()?;
    ReferenceSet::new(emb, labels)
}

/// Creates `dir` and its parents.
///
/// # Errors
/// [`ClassifyError::Io`] naming the folder.
pub(crate) fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| ClassifyError::Io {
        path: dir.to_owned(),
        source,
    })
}

/// Checks the `weights_digest` of a `classifier.json` (written since the second format's
/// atomic saves; older files have none) against the weights' bytes.
fn check_digest(jpath: &Path, meta: &Value, weights: &[u8]) -> Result<()> {
    let Some(want) = meta.get("weights_digest") else {
        return Ok(());
    };
    let bad = |reason: String| ClassifyError::Checkpoint {
        path: jpath.to_owned(),
        reason,
    };
    let want = want
        .as_str()
        .ok_or_else(|| bad("weights_digest: not a string".into()))?;
    let got = weights_digest(weights);
    if want != got {
        return Err(bad(format!(
            "weights_digest: classifier.safetensors ({got}) is not the file this \
             classifier.json was written with ({want})"
        )));
    }
    Ok(())
}

/// The largest metadata file read: its few fields take a few hundred bytes.
const MAX_JSON_BYTES: u64 = 1 << 20;

/// Reads a JSON metadata file.
///
/// # Errors
/// [`ClassifyError::Checkpoint`] naming the file when it is missing or not JSON.
pub(crate) fn read_json(path: &Path) -> Result<Value> {
    let bad = |reason: String| ClassifyError::Checkpoint {
        path: path.to_owned(),
        reason,
    };
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_JSON_BYTES + 1).read_to_string(&mut text))
        .map_err(|e| bad(e.to_string()))?;
    if text.len() as u64 > MAX_JSON_BYTES {
        return Err(bad(format!("more than {MAX_JSON_BYTES} bytes")));
    }
    serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
}

/// Writes a JSON metadata file, pretty-printed.
///
/// # Errors
/// [`ClassifyError::Io`] when it cannot be written.
pub(crate) fn write_json(path: &Path, value: &Value) -> Result<()> {
    // Serialising a Value cannot fail.
    let text = serde_json::to_string_pretty(value).unwrap_or_default() + "\n";
    std::fs::write(path, text).map_err(|source| ClassifyError::Io {
        path: path.to_owned(),
        source,
    })
}

impl TileClassifier for VegetationClassifier {
    fn classify_into(
        &mut self,
        image: RgbImageView<'_>,
        tiles: TileGrid,
        out: &mut Vec<TileClassification>,
    ) -> vern_core::Result<()> {
        out.clear();
        let r = self
            .classify_tiles(image, tiles)
            .map_err(vern_core::Error::component)?;
        out.extend(r);
        Ok(())
    }

    fn features(&self) -> Option<vern_core::TileFeatures<'_>> {
        (!self.features.is_empty()).then(|| vern_core::TileFeatures {
            rows: &self.features,
            dim: self.feature_dim(),
        })
    }

    fn adapt(
        &mut self,
        references: &[vern_core::ExperiencedTile<'_>],
        held_out: &[vern_core::ExperiencedTile<'_>],
    ) -> vern_core::Result<bool> {
        VegetationClassifier::adapt(self, references, held_out)
            .map(|_| true)
            .map_err(vern_core::Error::component)
    }

    fn reset_adaptation(&mut self) {
        VegetationClassifier::reset_adaptation(self);
    }
}
