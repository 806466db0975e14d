//! Siamese training from a folder per class: balanced seeded pairs, augmentations, the
//! contrastive loss, AdamW, batch norm in training mode, a validation split with early
//! stopping on its loss, a backbone from a torchvision checkpoint, resumable checkpoints,
//! evaluation by nearest references, and the calibration of the exported classifier.

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Tensor, Var};
use rayon::prelude::*;
use vern_core::VegetationClass;

use crate::augment::Augment;
use crate::calibrate::{Calibration, CalibrationConfig};
use crate::classifier::{ReferenceSet, VegetationClassifier, create_dir, read_json, write_json};
use crate::data::{FolderDataset, ImageSet};
use crate::embed::{EmbeddingConfig, EmbeddingNet, contrastive_loss, pair_distance};
use crate::error::{ClassifyError, Result};
use crate::files::{Writes, write_atomic};
use crate::metrics::Metrics;
use crate::params::{ParamStore, read_safetensors, write_safetensors};
use crate::rng::Rng;
use crate::spec::{CheckpointSpec, TrainConfigSpec};

/// How to train.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainConfig {
    /// The network.
    pub embedding: EmbeddingConfig,
    /// Pairs a step (default 8: a batch of 16 images).
    pub pairs_per_step: usize,
    /// Steps an epoch (default 50).
    pub steps_per_epoch: usize,
    /// Epochs (default 30).
    pub epochs: usize,
    /// AdamW's learning rate (default 3e-3).
    pub lr: f64,
    /// AdamW's decoupled weight decay (default 1e-4).
    pub weight_decay: f64,
    /// The contrastive loss's margin (default 1.0, for distances in `[0, 2]`).
    pub margin: f64,
    /// Share of each class held out for validation (default 0.15).
    pub val_fraction: f64,
    /// References a class for validation and for the exported classifier (default 16).
    pub refs_per_class: usize,
    /// The augmentations of training images (default [`Augment::default`]).
    pub augment: Augment,
    /// Stop after this many epochs without a lower validation loss, and keep the weights of
    /// the best epoch (default 8; 0 trains every epoch and keeps the last).
    pub patience: usize,
    /// Seed of the initial weights, the split and the pairs (default 0).
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            embedding: EmbeddingConfig::default(),
            pairs_per_step: 8,
            steps_per_epoch: 50,
            epochs: 30,
            lr: 3e-3,
            weight_decay: 1e-4,
            margin: 1.0,
            val_fraction: 0.15,
            refs_per_class: 16,
            augment: Augment::default(),
            patience: 8,
            seed: 0,
        }
    }
}

impl TrainConfig {
    fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("pairs_per_step", self.pairs_per_step),
            ("steps_per_epoch", self.steps_per_epoch),
            ("refs_per_class", self.refs_per_class),
        ] {
            if v == 0 {
                return Err(ClassifyError::from(vern_core::ConfigViolation::new(
                    field,
                    0.0,
                    "must be at least 1",
                )));
            }
        }
        self.augment.validate()?;
        crate::error::positive("lr", self.lr)?;
        crate::error::positive("margin", self.margin)?;
        vern_core::require_non_negative("weight_decay", self.weight_decay)?;
        if !(0.0..1.0).contains(&self.val_fraction) {
            return Err(ClassifyError::from(vern_core::ConfigViolation::new(
                "val_fraction",
                self.val_fraction,
                "must lie in [0, 1)",
            )));
        }
        Ok(())
    }
}

/// AdamW (decoupled weight decay), as PyTorch's `torch.optim.AdamW`, with its moments
/// exposed so that a checkpoint can hold them.
#[derive(Debug)]
pub struct AdamW {
    params: Vec<(String, Var, Tensor, Tensor)>,
    step: u64,
    lr: f64,
    weight_decay: f64,
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const ADAM_EPS: f64 = 1e-8;

impl AdamW {
    /// An optimiser of `params` (name, tensor).
    ///
    /// # Errors
    /// candle's, only for an out-of-memory.
    pub fn new(params: Vec<(String, Var)>, lr: f64, weight_decay: f64) -> Result<Self> {
        let params = params
            .into_iter()
            .map(|(n, v)| {
                let z = v.as_tensor().zeros_like()?;
                Ok((n, v, z.clone(), z))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            params,
            step: 0,
            lr,
            weight_decay,
        })
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One update from the gradients of `loss`.
    ///
    /// # Errors
    /// candle's.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        self.step(&loss.backward()?)
    }

    /// One update from `grads` (as `loss.backward()` gives them; parameters without a
    /// gradient keep their values and moments).
    ///
    /// # Errors
    /// candle's.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step += 1;
        let t = self.step as i32;
        let (c1, c2) = (1.0 - BETA1.powi(t), 1.0 - BETA2.powi(t));
        let (lr, decay) = (self.lr, 1.0 - self.lr * self.weight_decay);
        let Some((_, first, _, _)) = self.params.first() else {
            return Ok(());
        };
        let on_cpu = first.device().is_cpu();
        // On the CPU one pass over plain values a parameter, the parameters in parallel:
        // the same arithmetic as tensor ops costs about 12 small ops a parameter (some 1800 a
        // step for MobileNetV3-Small), each allocating and dispatching.
        self.params
            .par_iter_mut()
            .try_for_each(|(_, var, m, v)| -> Result<()> {
                let Some(g) = grads.get(var.as_tensor()) else {
                    return Ok(());
                };
                if on_cpu && g.dtype() == DType::F32 && var.dtype() == DType::F32 {
                    adamw_values(var, m, v, g, [c1, c2, lr, decay])
                } else {
                    adamw_tensors(var, m, v, g, [c1, c2, lr, decay])
                }
            })
    }

    fn state(&self, out: &mut HashMap<String, Tensor>) {
        for (n, _, m, v) in &self.params {
            out.insert(format!("adamw.m.{n}"), m.clone());
            out.insert(format!("adamw.v.{n}"), v.clone());
        }
    }

    fn load_state(&mut self, tensors: &HashMap<String, Tensor>, step: u64) -> Result<()> {
        for (n, var, m, v) in &mut self.params {
            for (slot, key) in [
                (&mut *m, format!("adamw.m.{n}")),
                (&mut *v, format!("adamw.v.{n}")),
            ] {
                let t = tensors
                    .get(&key)
                    .ok_or_else(|| ClassifyError::MissingTensor {
                        name: key.clone(),
                        expected: var.dims().to_vec(),
                    })?;
                if t.dims() != var.dims() {
                    return Err(ClassifyError::ShapeMismatch {
                        name: key,
                        expected: var.dims().to_vec(),
                        got: t.dims().to_vec(),
                    });
                }
                *slot = t.clone();
            }
        }
        self.step = step;
        Ok(())
    }
}

/// One AdamW update of `var` with its moments `m`, `v` from the gradient `g`, in tensor ops;
/// `k` holds the two bias corrections, the learning rate and the decay factor.
fn adamw_tensors(var: &Var, m: &mut Tensor, v: &mut Tensor, g: &Tensor, k: [f64; 4]) -> Result<()> {
    let [c1, c2, lr, decay] = k;
    *m = ((&*m * BETA1)? + (g * (1.0 - BETA1))?)?;
    *v = ((&*v * BETA2)? + (g.sqr()? * (1.0 - BETA2))?)?;
    let mhat = (&*m / c1)?;
    let vhat = (&*v / c2)?;
    let update = (mhat / (vhat.sqrt()? + ADAM_EPS)?)?;
    let decayed = (var.as_tensor() * decay)?;
    var.set(&(decayed - (update * lr)?)?)?;
    Ok(())
}

/// [`adamw_tensors`] in one pass over the values (f32 tensors on the CPU).
fn adamw_values(var: &Var, m: &mut Tensor, v: &mut Tensor, g: &Tensor, k: [f64; 4]) -> Result<()> {
    let [c1, c2, lr, decay] = k;
    let values = |t: &Tensor| t.flatten_all()?.to_dtype(DType::F32)?.to_vec1::<f32>();
    let (gv, mut mv, mut vv, mut pv) = (values(g)?, values(m)?, values(v)?, values(var)?);
    let (b1, b2) = (BETA1 as f32, BETA2 as f32);
    let (c1, c2, lr, decay, eps) = (
        c1 as f32,
        c2 as f32,
        lr as f32,
        decay as f32,
        ADAM_EPS as f32,
    );
    for (((p, m), v), g) in pv.iter_mut().zip(&mut mv).zip(&mut vv).zip(&gv) {
        *m = *m * b1 + g * (1.0 - b1);
        *v = *v * b2 + g * g * (1.0 - b2);
        let update = (*m / c1) / ((*v / c2).sqrt() + eps);
        *p = *p * decay - update * lr;
    }
    let (shape, dev) = (var.shape().clone(), var.device().clone());
    *m = Tensor::from_vec(mv, shape.clone(), &dev)?;
    *v = Tensor::from_vec(vv, shape.clone(), &dev)?;
    var.set(&Tensor::from_vec(pv, shape, &dev)?)?;
    Ok(())
}

/// What an epoch did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpochReport {
    /// The epoch just finished, from 1.
    pub epoch: usize,
    /// Mean training loss over its steps.
    pub loss: f64,
    /// The contrastive loss on the validation pairs (evaluation mode), if there is a
    /// validation split.
    pub val_loss: Option<f64>,
    /// `true` when the validation loss is the lowest so far (its weights are kept).
    pub best: bool,
    /// Validation metrics (nearest references from the training split), if there is a
    /// validation split.
    pub val: Option<Metrics>,
}

/// `true` for a name of a file in the folder itself: no separator, not `.` or `..`.
fn is_plain_name(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains(['/', '\\'])
        && Path::new(name).file_name().is_some()
}

/// A training run.
#[derive(Debug)]
pub struct Trainer {
    config: TrainConfig,
    ps: ParamStore,
    net: EmbeddingNet,
    opt: AdamW,
    train: ImageSet,
    val: ImageSet,
    by_class: [Vec<usize>; VegetationClass::COUNT],
    val_pairs: (Vec<usize>, Vec<usize>, Vec<f32>),
    ref_images: Option<ImageSet>,
    best: Option<Best>,
    rng: Rng,
    epoch: usize,
}

/// The epoch of least validation loss and its weights.
#[derive(Debug)]
struct Best {
    loss: f64,
    epoch: usize,
    weights: HashMap<String, Tensor>,
}

/// At most this many validation pairs (a positive and a negative an image).
const MAX_VAL_PAIRS: usize = 512;

/// The fixed validation pairs of `set`: each image with another of its class (where there is
/// one) and with one of another class, seeded.
fn validation_pairs(set: &ImageSet, seed: u64) -> (Vec<usize>, Vec<usize>, Vec<f32>) {
    let by_class = set.by_class();
    let mut rng = Rng::new(seed ^ 0x7A11_DA7E);
    let (mut a, mut b, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for (i, c) in set.labels.iter().enumerate() {
        let same = &by_class[c.index()];
        if same.len() >= 2 {
            let mut j = same[rng.below(same.len())];
            while j == i {
                j = same[rng.below(same.len())];
            }
            a.push(i);
            b.push(j);
            y.push(1.0);
        }
        let others: Vec<usize> = (0..VegetationClass::COUNT)
            .filter(|&k| k != c.index() && !by_class[k].is_empty())
            .collect();
        if !others.is_empty() {
            let of = &by_class[others[rng.below(others.len())]];
            a.push(i);
            b.push(of[rng.below(of.len())]);
            y.push(0.0);
        }
    }
    let n = a.len().min(MAX_VAL_PAIRS);
    // Spread the kept pairs over the whole set when there are more than the cap.
    let keep: Vec<usize> = (0..n).map(|k| k * a.len() / n.max(1)).collect();
    (
        keep.iter().map(|&k| a[k]).collect(),
        keep.iter().map(|&k| b[k]).collect(),
        keep.iter().map(|&k| y[k]).collect(),
    )
}

impl Trainer {
    /// A new run on `dataset`, on `device`.
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] for a bad configuration; [`ClassifyError::Dataset`]
    /// when a class has fewer than two readable training images.
    pub fn new(config: TrainConfig, dataset: &FolderDataset, device: &Device) -> Result<Self> {
        config.validate()?;
        let (train_files, val_files) = dataset.split(config.val_fraction, config.seed);
        let s = config.embedding.input_size;
        let train = ImageSet::load(&train_files, s);
        let val = ImageSet::load(&val_files, s);
        let by_class = train.by_class();
        if let Some(c) = VegetationClass::ALL
            .iter()
            .find(|c| by_class[c.index()].len() < 2)
        {
            return Err(ClassifyError::Dataset {
                root: dataset.root().to_owned(),
                reason: format!("class {c} has fewer than two readable training images"),
            });
        }
        let ps = ParamStore::new(device, config.seed);
        let net = EmbeddingNet::new(config.embedding, ps.var_builder())?;
        let opt = AdamW::new(ps.trainable(), config.lr, config.weight_decay)?;
        let val_pairs = validation_pairs(&val, config.seed);
        Ok(Self {
            config,
            ps,
            net,
            opt,
            train,
            val,
            by_class,
            val_pairs,
            ref_images: None,
            best: None,
            rng: Rng::new(config.seed ^ 0x5A17),
            epoch: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// Epochs done.
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// Optimiser steps done.
    pub fn steps(&self) -> u64 {
        self.opt.steps()
    }

    /// The training and validation images (with the files they skipped).
    pub fn images(&self) -> (&ImageSet, &ImageSet) {
        (&self.train, &self.val)
    }

    /// The network's tensors.
    pub fn params(&self) -> &ParamStore {
        &self.ps
    }

    /// Starts the backbone from a torchvision MobileNetV3 checkpoint (`tensors` under
    /// torchvision's state_dict names, as `tools/torchvision_to_safetensors.py` writes
    /// them): every `features.*` tensor, batch-norm statistics included, is set from it; the
    /// projection to the embedding starts fresh, and the checkpoint's `classifier.*` head is
    /// not used. Returns the keys of `tensors` that were not used. Call it before the first
    /// step.
    ///
    /// # Errors
    /// [`ClassifyError::MissingTensor`] or [`ClassifyError::ShapeMismatch`] naming the
    /// first tensor that the checkpoint lacks or holds in another shape (another
    /// architecture or width); [`ClassifyError::BadTensorValue`] for a value that is not
    /// finite or a negative running variance. Nothing is changed on error.
    pub fn load_backbone(&mut self, tensors: &HashMap<String, Tensor>) -> Result<Vec<String>> {
        let features: HashMap<String, Tensor> = tensors
            .iter()
            .filter(|(k, _)| k.starts_with("features."))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        crate::params::check_values(&features)?;
        let mut unused = self.ps.load_from(&features, "features.")?;
        unused.extend(
            tensors
                .keys()
                .filter(|k| !k.starts_with("features."))
                .cloned(),
        );
        unused.sort();
        Ok(unused)
    }

    /// Takes the references of the exported classifier from `set` (every image of it, by
    /// class) instead of spreading them over the training images.
    ///
    /// # Errors
    /// [`ClassifyError::References`] when a class has no image in `set` or its images are
    /// of another size than the network's input.
    pub fn set_reference_images(&mut self, set: ImageSet) -> Result<()> {
        if set.size != self.config.embedding.input_size {
            return Err(ClassifyError::References(format!(
                "reference images of {} px for a network of {} px",
                set.size, self.config.embedding.input_size
            )));
        }
        if let Some(c) = VegetationClass::ALL
            .iter()
            .find(|c| !set.labels.contains(c))
        {
            return Err(ClassifyError::References(format!(
                "no reference image of class {c}"
            )));
        }
        self.ref_images = Some(set);
        Ok(())
    }

    /// The epoch of least validation loss so far, and that loss.
    pub fn best_epoch(&self) -> Option<(usize, f64)> {
        self.best.as_ref().map(|b| (b.epoch, b.loss))
    }

    /// `true` when early stopping says to stop: [`TrainConfig::patience`] epochs have passed
    /// without a lower validation loss.
    pub fn should_stop(&self) -> bool {
        let p = self.config.patience;
        p > 0
            && self
                .best
                .as_ref()
                .is_some_and(|b| self.epoch >= b.epoch + p)
    }

    /// Sets the network to the weights of the epoch of least validation loss, when early
    /// stopping is on and there is one. Returns that epoch.
    ///
    /// # Errors
    /// candle's.
    pub fn restore_best(&mut self) -> Result<Option<usize>> {
        if self.config.patience == 0 {
            return Ok(None);
        }
        match &self.best {
            Some(b) => {
                self.ps.load_from(&b.weights, "")?;
                Ok(Some(b.epoch))
            }
            None => Ok(None),
        }
    }

    /// The contrastive loss on the fixed validation pairs, in evaluation mode.
    ///
    /// # Errors
    /// candle's.
    pub fn validation_loss(&self) -> Result<Option<f64>> {
        let (a, b, y) = &self.val_pairs;
        if y.is_empty() {
            return Ok(None);
        }
        let idx: Vec<usize> = (0..self.val.len()).collect();
        let e = self.embed_images(&self.val, &idx)?;
        let dev = e.device().clone();
        let ids =
            |v: &[usize]| Tensor::from_vec(v.iter().map(|&i| i as u32).collect(), v.len(), &dev);
        let d = pair_distance(&e.index_select(&ids(a)?, 0)?, &e.index_select(&ids(b)?, 0)?)?;
        let y = Tensor::from_slice(y, y.len(), &dev)?;
        let loss = contrastive_loss(&d, &y, self.config.margin)?;
        Ok(Some(loss.to_scalar::<f32>()? as f64))
    }

    /// A balanced batch of pairs: half of one class (y = 1), half of two (y = 0).
    fn sample_pairs(&mut self) -> (Vec<usize>, Vec<bool>, Vec<f32>) {
        let n = self.config.pairs_per_step;
        let (mut a, mut b, mut y) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for k in 0..n {
            let same = k % 2 == 0;
            let ca = self.rng.below(4);
            let cb = if same {
                ca
            } else {
                (ca + 1 + self.rng.below(3)) % 4
            };
            let pa = &self.by_class[ca];
            let ia = pa[self.rng.below(pa.len())];
            let pb = &self.by_class[cb];
            let mut ib = pb[self.rng.below(pb.len())];
            while same && ib == ia {
                ib = pb[self.rng.below(pb.len())];
            }
            a.push(ia);
            b.push(ib);
            y.push(if same { 1.0 } else { 0.0 });
        }
        let mut idx = a;
        idx.extend(b);
        let flip: Vec<bool> = idx
            .iter()
            .map(|_| self.config.augment.flip && self.rng.below(2) == 1)
            .collect();
        (idx, flip, y)
    }

    /// One optimiser step on a fresh batch of pairs: both images of every pair go through
    /// the one network as one batch (batch statistics over both), the contrastive loss,
    /// AdamW. Returns the loss.
    ///
    /// # Errors
    /// candle's.
    pub fn step(&mut self) -> Result<f32> {
        // In one rayon task: the step's few thousand ops then split their loops from inside
        // the pool rather than each crossing into it from outside.
        rayon::scope(|_| self.step_in_pool())
    }

    fn step_in_pool(&mut self) -> Result<f32> {
        let (idx, flip, y) = self.sample_pairs();
        let n = y.len();
        let aug = self.config.augment;
        let x = if aug.is_none() || aug == Augment::FLIP_ONLY {
            self.train.batch(&idx, &flip, self.ps.device())?
        } else {
            self.train
                .augmented_batch(&idx, &aug, &mut self.rng, self.ps.device())?
        };
        let e = self.net.embed(&x, true)?;
        let d = pair_distance(&e.narrow(0, 0, n)?, &e.narrow(0, n, n)?)?;
        let y = Tensor::from_vec(y, n, self.ps.device())?;
        let loss = contrastive_loss(&d, &y, self.config.margin)?;
        self.opt.backward_step(&loss)?;
        self.ps.count_batch();
        Ok(loss.to_scalar::<f32>()?)
    }

    /// One epoch of steps, then validation: the validation loss (the best epoch's weights
    /// are kept for [`Trainer::restore_best`]) and the nearest-reference metrics.
    /// `progress` is called after every step with the step within the epoch, the steps an
    /// epoch and the loss.
    ///
    /// # Errors
    /// candle's.
    pub fn run_epoch(
        &mut self,
        mut progress: impl FnMut(usize, usize, f32),
    ) -> Result<EpochReport> {
        let steps = self.config.steps_per_epoch;
        let mut sum = 0.0;
        for k in 0..steps {
            let l = self.step()?;
            sum += l as f64;
            progress(k + 1, steps, l);
        }
        self.epoch += 1;
        let val = if self.val.is_empty() {
            None
        } else {
            Some(self.evaluate(&self.val)?)
        };
        let val_loss = self.validation_loss()?;
        let best = match val_loss {
            Some(l) if self.best.as_ref().is_none_or(|b| l < b.loss) => {
                let weights = if self.config.patience > 0 {
                    // Deep copies: the optimiser updates the network's tensors in place.
                    self.ps
                        .to_map()?
                        .into_iter()
                        .map(|(k, t)| Ok((k, t.copy()?)))
                        .collect::<Result<HashMap<_, _>>>()?
                } else {
                    HashMap::new()
                };
                self.best = Some(Best {
                    loss: l,
                    epoch: self.epoch,
                    weights,
                });
                true
            }
            _ => false,
        };
        Ok(EpochReport {
            epoch: self.epoch,
            loss: sum / steps as f64,
            val_loss,
            best,
            val,
        })
    }

    /// Unit embeddings of `set`'s images `idx` in evaluation mode, in batches of 32.
    fn embed_images(&self, set: &ImageSet, idx: &[usize]) -> Result<Tensor> {
        let mut parts = Vec::new();
        for chunk in idx.chunks(32) {
            let x = set.batch(chunk, &[], self.ps.device())?;
            parts.push(self.net.embed(&x, false)?);
        }
        Ok(Tensor::cat(&parts, 0)?)
    }

    /// The reference set, embedded, with each reference's file name: every image given to
    /// [`Trainer::set_reference_images`], else `refs_per_class` training images a class,
    /// spread evenly over each class's images.
    ///
    /// # Errors
    /// candle's.
    pub fn references(&self) -> Result<ReferenceSet> {
        let (set, idx, labels) = match &self.ref_images {
            Some(set) => (set, (0..set.len()).collect(), set.labels.clone()),
            None => {
                let mut idx = Vec::new();
                let mut labels = Vec::new();
                for c in VegetationClass::ALL {
                    let of = &self.by_class[c.index()];
                    let k = self.config.refs_per_class.min(of.len());
                    for j in 0..k {
                        idx.push(of[j * of.len() / k]);
                        labels.push(c);
                    }
                }
                (&self.train, idx, labels)
            }
        };
        let sources = idx.iter().map(|&i| set.file_name(i)).collect();
        ReferenceSet::new(self.embed_images(set, &idx)?, labels)?.with_sources(sources)
    }

    /// Accuracy, macro F1 and confusion of nearest-reference classification on `set`.
    ///
    /// # Errors
    /// candle's.
    pub fn evaluate(&self, set: &ImageSet) -> Result<Metrics> {
        let refs = self.references()?;
        let idx: Vec<usize> = (0..set.len()).collect();
        let e = self.embed_images(set, &idx)?;
        let v = refs.nearest(&e)?;
        Ok(Metrics::from_pairs(
            set.labels.iter().zip(&v).map(|(t, (p, _))| (*t, *p)),
        ))
    }

    /// Writes a checkpoint into `dir`: `checkpoint-<step>.safetensors` (the network, AdamW's
    /// moments), `best-<epoch>.safetensors` (the best epoch's weights, with early stopping)
    /// and, last, `checkpoint.json` (step, epoch, sampler state, configuration, and the names
    /// of those two files). Each file is written whole or not at all, and `checkpoint.json`
    /// names only files already in place, so a run killed at any point resumes from the last
    /// checkpoint whose `checkpoint.json` was written; the files no checkpoint names any more
    /// are removed after it.
    ///
    /// # Errors
    /// [`ClassifyError::Io`] or [`ClassifyError::WeightsFile`] when they cannot be written.
    pub fn save_checkpoint(&self, dir: impl AsRef<Path>) -> Result<()> {
        self.save_checkpoint_cut(dir.as_ref(), &mut Writes::all())
    }

    /// [`Trainer::save_checkpoint`], stopping where `writes` runs out, as a kill would.
    pub(crate) fn save_checkpoint_cut(&self, dir: &Path, writes: &mut Writes) -> Result<()> {
        create_dir(dir)?;
        let step = self.opt.steps();
        let weights = format!("checkpoint-{step}.safetensors");
        let mut map = self.ps.to_map()?;
        self.opt.state(&mut map);
        if !write_atomic(&dir.join(&weights), writes, |p| write_safetensors(p, &map))? {
            return Ok(());
        }
        let mut meta = CheckpointSpec {
            format: Some(2),
            step,
            epoch: self.epoch,
            rng_state: self.rng.state().to_string(),
            config: TrainConfigSpec::from(&self.config),
            weights: Some(weights.clone()),
            best_epoch: None,
            best_loss: None,
            best_weights: None,
        };
        let mut keep = vec![weights];
        if let Some(b) = &self.best {
            meta.best_epoch = Some(b.epoch);
            meta.best_loss = Some(b.loss);
            if !b.weights.is_empty() {
                let best = format!("best-{}.safetensors", b.epoch);
                let put = |p: &Path| write_safetensors(p, &b.weights);
                if !write_atomic(&dir.join(&best), writes, put)? {
                    return Ok(());
                }
                meta.best_weights = Some(best.clone());
                keep.push(best);
            }
        }
        let meta = serde_json::to_value(&meta).map_err(|e| ClassifyError::Checkpoint {
            path: dir.join("checkpoint.json"),
            reason: e.to_string(),
        })?;
        let put = |p: &Path| write_json(p, &meta);
        if !write_atomic(&dir.join("checkpoint.json"), writes, put)? || !writes.next() {
            return Ok(());
        }
        // The checkpoint is in place: what no checkpoint names any more goes, the files of
        // the first format and partial files of a save that was cut included.
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let ours = name.ends_with(".safetensors")
                    && (name.starts_with("checkpoint") || name.starts_with("best"));
                let partial = name.starts_with('.') && name.ends_with(".partial");
                if (ours && !keep.contains(&name)) || partial {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        Ok(())
    }

    /// Resumes the run saved in `dir` on `dataset`: the configuration, the network, AdamW's
    /// moments, the epoch and the pair sampler continue where they stopped.
    ///
    /// # Errors
    /// [`ClassifyError::Checkpoint`] for a missing or malformed `checkpoint.json` (a field
    /// this crate does not know or of the wrong type is named with its path); the
    /// weights' errors; as [`Trainer::new`].
    pub fn resume(dir: impl AsRef<Path>, dataset: &FolderDataset, device: &Device) -> Result<Self> {
        let dir = dir.as_ref();
        let jpath = dir.join("checkpoint.json");
        let bad = |reason: String| ClassifyError::Checkpoint {
            path: jpath.clone(),
            reason,
        };
        let meta: CheckpointSpec = crate::spec::from_value(read_json(&jpath)?).map_err(bad)?;
        let config = meta
            .config
            .config()
            .map_err(|e| bad(format!("config.{e}")))?;
        let step = meta.step;
        let epoch = meta.epoch;
        let rng_state: u64 = meta.rng_state.parse().map_err(|_| {
            bad(format!(
                "rng_state: {:?} is not a whole number",
                meta.rng_state
            ))
        })?;
        // The first format wrote fixed names; the second names its files, and its weights
        // file carries the step it was written at.
        let weights = match &meta.weights {
            None => "checkpoint.safetensors".to_owned(),
            Some(w) => {
                if !is_plain_name(w) {
                    return Err(bad(format!(
                        "weights: {w:?} is not a file name in the folder"
                    )));
                }
                if *w != format!("checkpoint-{step}.safetensors") {
                    return Err(bad(format!(
                        "weights: {w} does not belong to step {step}, which the \
                         checkpoint is at"
                    )));
                }
                w.clone()
            }
        };
        let best_file = match &meta.best_weights {
            None => "best.safetensors".to_owned(),
            Some(w) if is_plain_name(w) => w.clone(),
            Some(w) => {
                return Err(bad(format!(
                    "best_weights: {w:?} is not a file name in the folder"
                )));
            }
        };
        let mut t = Self::new(config, dataset, device)?;
        let tensors = read_safetensors(&dir.join(weights), device)?;
        t.ps.load_from(&tensors, "")?;
        t.opt.load_state(&tensors, step)?;
        t.epoch = epoch;
        t.rng = Rng::from_state(rng_state);
        if let (Some(be), Some(bl)) = (meta.best_epoch, meta.best_loss) {
            let weights = if t.config.patience > 0 {
                read_safetensors(&dir.join(&best_file), device)?
            } else {
                HashMap::new()
            };
            t.best = Some(Best {
                loss: bl,
                epoch: be,
                weights,
            });
        }
        Ok(t)
    }

    /// The trained classifier, with `refs_per_class` references a class from the training
    /// images, and confidence sharpness `alpha` ([`DEFAULT_ALPHA`](crate::DEFAULT_ALPHA) is a good
    /// start).
    ///
    /// # Errors
    /// candle's; [`ClassifyError::InvalidConfig`] for a bad `alpha`.
    pub fn classifier(&self, alpha: f32) -> Result<VegetationClassifier> {
        let refs = self.references()?;
        VegetationClassifier::new(self.ps.clone(), self.net.clone(), refs, alpha)
    }

    /// [`Trainer::classifier`], calibrated on the validation split: its confidence is how
    /// often a validation tile at that distance was classified right, and a tile farther
    /// than the validation tiles gets a chance-level confidence.
    ///
    /// # Errors
    /// [`ClassifyError::Calibration`] when the validation split holds fewer than two
    /// images; as [`Trainer::classifier`].
    pub fn calibrated_classifier(
        &self,
        alpha: f32,
        config: CalibrationConfig,
    ) -> Result<(VegetationClassifier, Calibration)> {
        let mut c = self.classifier(alpha)?;
        let cal = c.calibrate(&self.val, config)?;
        Ok((c, cal))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    /// A folder of 6 small images a class, each class its own colour with noise.
    fn tiny_dataset(root: &Path) -> FolderDataset {
        for (i, class) in VegetationClass::ALL.iter().enumerate() {
            let dir = root.join(class.name());
            std::fs::create_dir_all(&dir).unwrap();
            for k in 0..6u32 {
                let img = image::RgbImage::from_fn(24, 24, |x, y| {
                    let n = ((x * 7 + y * 13 + k * 31) % 40) as u8;
                    image::Rgb([60 * i as u8 + n, 200 - 40 * i as u8 + n, 30 + n])
                });
                img.save(dir.join(format!("{k}.png"))).unwrap();
            }
        }
        FolderDataset::open(root).unwrap()
    }

    fn tiny_config() -> TrainConfig {
        let mut c = TrainConfig::default();
        c.embedding.backbone.width = 0.25;
        c.embedding.dim = 8;
        c.embedding.input_size = 32;
        c.pairs_per_step = 4;
        c.steps_per_epoch = 2;
        c.epochs = 3;
        c.val_fraction = 0.34;
        c.refs_per_class = 2;
        c.patience = 3;
        c
    }

    fn same_params(a: &Trainer, b: &Trainer) -> bool {
        let (pa, pb) = (a.ps.to_map().unwrap(), b.ps.to_map().unwrap());
        pa.len() == pb.len()
            && pa.iter().all(|(name, ta)| {
                // As f64: exact for the f32 weights and the i64 batch counters alike.
                let v = |t: &Tensor| {
                    let t = t.flatten_all().unwrap().to_dtype(DType::F64).unwrap();
                    t.to_vec1::<f64>().unwrap()
                };
                v(ta) == v(&pb[name])
            })
    }

    fn copy_dir(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap().flatten() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }

    /// A save stopped before each of its writes in turn, as a kill would stop it, leaves a
    /// folder that resumes exactly at the checkpoint before or the one being written.
    #[test]
    fn a_checkpoint_cut_at_any_write_resumes_exactly_from_the_last_whole_one() {
        let root = std::env::temp_dir().join(format!("vern-cut-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let ds = tiny_dataset(&root.join("data"));
        let dev = Device::Cpu;
        let mut a = Trainer::new(tiny_config(), &ds, &dev).unwrap();
        a.run_epoch(|_, _, _| {}).unwrap();
        let first = root.join("first");
        a.save_checkpoint(&first).unwrap();
        let at_first = Trainer::resume(&first, &ds, &dev).unwrap();
        assert!(same_params(&a, &at_first));
        a.run_epoch(|_, _, _| {}).unwrap();
        assert!(a.best.as_ref().is_some_and(|b| !b.weights.is_empty()));
        // Weights, best weights and the metadata, each a temporary file and a rename, then the
        // removal of what no checkpoint names.
        const WRITES: usize = 7;
        for cuts in 0..=WRITES {
            let dir = root.join(format!("cut{cuts}"));
            copy_dir(&first, &dir);
            let mut writes = Writes::cut_before(cuts);
            a.save_checkpoint_cut(&dir, &mut writes).unwrap();
            assert_eq!(writes.done(), cuts, "a save makes {WRITES} writes");
            let whole = cuts == WRITES;
            let b = Trainer::resume(&dir, &ds, &dev).unwrap();
            let (want, epoch) = if b.epoch() == 1 {
                (&at_first, 1)
            } else {
                (&a, 2)
            };
            assert_eq!((b.epoch(), b.steps()), (epoch, want.steps()), "cut {cuts}");
            assert!(same_params(&b, want), "cut {cuts}");
            assert_eq!(b.best_epoch(), want.best_epoch(), "cut {cuts}");
            if whole {
                assert_eq!(epoch, 2);
                // Only the new checkpoint's three files are left.
                let mut names: Vec<String> = std::fs::read_dir(&dir)
                    .unwrap()
                    .flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect();
                names.sort();
                assert_eq!(
                    names,
                    [
                        format!("best-{}.safetensors", a.best_epoch().unwrap().0),
                        format!("checkpoint-{}.safetensors", a.steps()),
                        "checkpoint.json".to_owned()
                    ]
                );
            }
        }
        // No eighth write: a save with room for more stops at seven.
        let mut writes = Writes::cut_before(WRITES + 1);
        a.save_checkpoint_cut(&root.join("spare"), &mut writes)
            .unwrap();
        assert_eq!(writes.done(), WRITES);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_checkpoint_of_the_first_format_resumes_and_one_naming_another_steps_weights_is_refused() {
        let root = std::env::temp_dir().join(format!("vern-fmt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let ds = tiny_dataset(&root.join("data"));
        let dev = Device::Cpu;
        let mut a = Trainer::new(tiny_config(), &ds, &dev).unwrap();
        a.run_epoch(|_, _, _| {}).unwrap();
        let dir = root.join("ckpt");
        a.save_checkpoint(&dir).unwrap();
        let json_path = dir.join("checkpoint.json");
        let mut meta: Value =
            serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
        // The first format: fixed names, no file names in the metadata.
        let step = a.steps();
        std::fs::rename(
            dir.join(format!("checkpoint-{step}.safetensors")),
            dir.join("checkpoint.safetensors"),
        )
        .unwrap();
        std::fs::rename(dir.join("best-1.safetensors"), dir.join("best.safetensors")).unwrap();
        let second = meta.clone();
        let obj = meta.as_object_mut().unwrap();
        obj.remove("weights");
        obj.remove("best_weights");
        obj.insert("format".into(), json!(1));
        std::fs::write(&json_path, meta.to_string()).unwrap();
        let b = Trainer::resume(&dir, &ds, &dev).unwrap();
        assert!(same_params(&a, &b));
        // Weights of another step, or outside the folder: refused, and the reason says why.
        for (w, says) in [
            (
                format!("checkpoint-{}.safetensors", step + 1),
                "does not belong to step",
            ),
            ("../checkpoint.safetensors".to_owned(), "not a file name"),
        ] {
            let mut m = second.clone();
            m["weights"] = json!(w);
            std::fs::write(&json_path, m.to_string()).unwrap();
            match Trainer::resume(&dir, &ds, &dev) {
                Err(ClassifyError::Checkpoint { reason, .. }) => {
                    assert!(reason.contains(says), "{reason}")
                }
                other => panic!("{w}: {other:?}"),
            }
        }
        let _ = std::fs::remove_dir_all(&root);
    }

    /// One and two steps on `x^2` from x = 1, as `torch.optim.AdamW(lr=0.1,
    /// weight_decay=0.01)` computes them.
    #[test]
    fn adamw_matches_pytorch_by_hand() {
        let x = Var::from_tensor(&Tensor::new(&[1f32], &Device::Cpu).unwrap()).unwrap();
        let mut opt = AdamW::new(vec![("x".into(), x.clone())], 0.1, 0.01).unwrap();
        let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
        opt.backward_step(&loss).unwrap();
        // m-hat = 2, v-hat = 4: the update is 1; decay first: 1 * (1 - 0.001) - 0.1.
        let v = x.as_tensor().to_vec1::<f32>().unwrap()[0];
        assert!((v - 0.899).abs() < 1e-6, "{v}");
        let loss = x.as_tensor().sqr().unwrap().sum_all().unwrap();
        opt.backward_step(&loss).unwrap();
        // g = 1.798: m = 0.9*0.2 + 0.1*1.798, v = 0.999*0.004 + 0.001*1.798^2.
        let g = 2.0 * 0.899f64;
        let m = 0.9 * 0.2 + 0.1 * g;
        let vv = 0.999 * 0.004 + 0.001 * g * g;
        let upd = (m / (1.0 - 0.81)) / ((vv / (1.0 - 0.999f64.powi(2))).sqrt() + 1e-8);
        let want = 0.899 * (1.0 - 0.001) - 0.1 * upd;
        let got = x.as_tensor().to_vec1::<f32>().unwrap()[0] as f64;
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }

    /// The CPU's one-pass update and the tensor-op update (other devices) agree over steps
    /// with gradients of both signs and sizes.
    #[test]
    fn adamw_in_values_matches_adamw_in_tensor_ops() {
        let dev = Device::Cpu;
        let start = Tensor::randn(0f32, 1.0, (3, 5), &dev).unwrap();
        let (a, b) = (
            Var::from_tensor(&start.copy().unwrap()).unwrap(),
            Var::from_tensor(&start.copy().unwrap()).unwrap(),
        );
        let z = start.zeros_like().unwrap();
        let (mut ma, mut va, mut mb, mut vb) = (z.clone(), z.clone(), z.clone(), z);
        for t in 1..=4 {
            let g = (Tensor::randn(0f32, 1.0, (3, 5), &dev).unwrap() * 10f64.powi(t - 2)).unwrap();
            let k = [1.0 - BETA1.powi(t), 1.0 - BETA2.powi(t), 0.01, 1.0 - 1e-4];
            adamw_values(&a, &mut ma, &mut va, &g, k).unwrap();
            adamw_tensors(&b, &mut mb, &mut vb, &g, k).unwrap();
        }
        let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for (x, y) in [(a.as_tensor(), b.as_tensor()), (&ma, &mb), (&va, &vb)] {
            for (p, q) in flat(x).iter().zip(flat(y)) {
                assert!((p - q).abs() <= 1e-4 * q.abs().max(1.0), "{p} vs {q}");
            }
        }
        assert_ne!(
            flat(a.as_tensor()),
            flat(&start),
            "the update moved nothing"
        );
    }
}
