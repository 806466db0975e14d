//! Siamese training from a folder per class: balanced seeded pairs, the contrastive loss,
//! AdamW, batch norm in training mode, a validation split, resumable checkpoints, and
//! evaluation by nearest references.

use std::collections::HashMap;
use std::path::Path;

use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Tensor, Var};
use rayon::prelude::*;
use serde_json::{Value, json};
use vern_core::VegetationClass;

use crate::classifier::{
    ReferenceSet, VegetationClassifier, create_dir, embedding_config_from_json, read_json,
    write_json,
};
use crate::data::{FolderDataset, ImageSet};
use crate::embed::{EmbeddingConfig, EmbeddingNet, contrastive_loss, pair_distance};
use crate::error::{ClassifyError, Result};
use crate::metrics::Metrics;
use crate::params::{ParamStore, read_safetensors, write_safetensors};
use crate::rng::Rng;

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
    /// Flip images left to right at random (default true).
    pub flip: bool,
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
            flip: true,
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

    fn to_json(self) -> Value {
        let e = self.embedding;
        json!({
            "arch": e.backbone.arch.name(), "width": e.backbone.width,
            "bn_momentum": e.backbone.bn_momentum, "dim": e.dim,
            "input_size": e.input_size, "pairs_per_step": self.pairs_per_step,
            "steps_per_epoch": self.steps_per_epoch, "epochs": self.epochs, "lr": self.lr,
            "weight_decay": self.weight_decay, "margin": self.margin,
            "val_fraction": self.val_fraction, "refs_per_class": self.refs_per_class,
            "flip": self.flip, "seed": self.seed,
        })
    }

    fn from_json(v: &Value) -> Result<Self, String> {
        let f = |k: &str| v[k].as_f64().ok_or(format!("{k}: missing"));
        let u = |k: &str| {
            v[k].as_u64()
                .map(|x| x as usize)
                .ok_or(format!("{k}: missing"))
        };
        Ok(Self {
            embedding: embedding_config_from_json(v)?,
            pairs_per_step: u("pairs_per_step")?,
            steps_per_epoch: u("steps_per_epoch")?,
            epochs: u("epochs")?,
            lr: f("lr")?,
            weight_decay: f("weight_decay")?,
            margin: f("margin")?,
            val_fraction: f("val_fraction")?,
            refs_per_class: u("refs_per_class")?,
            flip: v["flip"].as_bool().ok_or("flip: missing")?,
            seed: v["seed"].as_u64().ok_or("seed: missing")?,
        })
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
    /// Validation metrics (nearest references from the training split), if there is a
    /// validation split.
    pub val: Option<Metrics>,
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
    rng: Rng,
    epoch: usize,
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
        Ok(Self {
            config,
            ps,
            net,
            opt,
            train,
            val,
            by_class,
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
            .map(|_| self.config.flip && self.rng.below(2) == 1)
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
        let x = self.train.batch(&idx, &flip, self.ps.device())?;
        let e = self.net.embed(&x, true)?;
        let d = pair_distance(&e.narrow(0, 0, n)?, &e.narrow(0, n, n)?)?;
        let y = Tensor::from_vec(y, n, self.ps.device())?;
        let loss = contrastive_loss(&d, &y, self.config.margin)?;
        self.opt.backward_step(&loss)?;
        self.ps.count_batch();
        Ok(loss.to_scalar::<f32>()?)
    }

    /// One epoch of steps, then validation. `progress` is called after every step with the
    /// step within the epoch, the steps an epoch and the loss.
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
            let val = self.val.clone();
            Some(self.evaluate(&val)?)
        };
        Ok(EpochReport {
            epoch: self.epoch,
            loss: sum / steps as f64,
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

    /// The reference set: `refs_per_class` training images a class, spread evenly over
    /// each class's images, embedded.
    ///
    /// # Errors
    /// candle's.
    pub fn references(&self) -> Result<ReferenceSet> {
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
        ReferenceSet::new(self.embed_images(&self.train, &idx)?, labels)
    }

    /// Accuracy, macro F1 and confusion of nearest-reference classification on `set`.
    ///
    /// # Errors
    /// candle's.
    pub fn evaluate(&self, set: &ImageSet) -> Result<Metrics> {
        let refs = self.references()?;
        let idx: Vec<usize> = (0..set.len()).collect();
        let e = self.embed_images(set, &idx)?;
        let v = refs.distances(&e)?;
        Ok(Metrics::from_pairs(set.labels.iter().zip(&v).map(
            |(t, row)| {
                let j = (0..4)
                    .min_by(|a, b| row[*a].total_cmp(&row[*b]))
                    .unwrap_or(0);
                (*t, VegetationClass::from_index(j).unwrap_or(*t))
            },
        )))
    }

    /// Writes `checkpoint.safetensors` (the network, AdamW's moments) and `checkpoint.json`
    /// (step, epoch, sampler state, configuration) into `dir`.
    ///
    /// # Errors
    /// [`ClassifyError::Io`] or [`ClassifyError::WeightsFile`] when they cannot be written.
    pub fn save_checkpoint(&self, dir: impl AsRef<Path>) -> Result<()> {
        let dir = dir.as_ref();
        create_dir(dir)?;
        let mut map = self.ps.to_map()?;
        self.opt.state(&mut map);
        write_safetensors(&dir.join("checkpoint.safetensors"), &map)?;
        let meta = json!({
            "format": 1,
            "step": self.opt.steps(),
            "epoch": self.epoch,
            "rng_state": self.rng.state().to_string(),
            "config": self.config.to_json(),
        });
        write_json(&dir.join("checkpoint.json"), &meta)
    }

    /// Resumes the run saved in `dir` on `dataset`: the configuration, the network, AdamW's
    /// moments, the epoch and the pair sampler continue where they stopped.
    ///
    /// # Errors
    /// [`ClassifyError::Checkpoint`] for a missing or malformed `checkpoint.json`; the
    /// weights' errors; as [`Trainer::new`].
    pub fn resume(dir: impl AsRef<Path>, dataset: &FolderDataset, device: &Device) -> Result<Self> {
        let dir = dir.as_ref();
        let jpath = dir.join("checkpoint.json");
        let bad = |reason: String| ClassifyError::Checkpoint {
            path: jpath.clone(),
            reason,
        };
        let meta = read_json(&jpath)?;
        let config =
            TrainConfig::from_json(&meta["config"]).map_err(|e| bad(format!("config.{e}")))?;
        let step = meta["step"]
            .as_u64()
            .ok_or_else(|| bad("step: missing".into()))?;
        let epoch = meta["epoch"]
            .as_u64()
            .ok_or_else(|| bad("epoch: missing".into()))? as usize;
        let rng_state: u64 = meta["rng_state"]
            .as_str()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad("rng_state: missing".into()))?;
        let mut t = Self::new(config, dataset, device)?;
        let tensors = read_safetensors(&dir.join("checkpoint.safetensors"), device)?;
        t.ps.load_from(&tensors, "")?;
        t.opt.load_state(&tensors, step)?;
        t.epoch = epoch;
        t.rng = Rng::from_state(rng_state);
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
