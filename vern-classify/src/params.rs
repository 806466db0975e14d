//! The network's named tensors: trainable parameters and batch-norm buffers, under
//! torchvision's state_dict names, loaded from and saved to safetensors.
//!
//! The layers are built from a candle-nn [`VarBuilder`], the way candle models find their
//! tensors (`vb.pp("features").pp(3)` is `features.3.`), so the network takes its tensors
//! from any of candle-nn's builders (a safetensors file, a `VarMap`) or from a
//! [`ParamStore`], which is one more backend of a `VarBuilder`: it keeps the tensors in
//! creation order, tells trainable weights from batch norm's running statistics, and draws
//! the initial weights from a seed, so that a training run repeats exactly.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};

use candle_core::{DType, Device, Shape, Tensor, Var};
use candle_nn::{Init, VarBuilder, var_builder::SimpleBackend};

use crate::error::{ClassifyError, Result};

/// Whether the optimiser updates a tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    /// A weight or bias.
    Trainable,
    /// A running statistic of batch norm (updated in training mode, not by the optimiser).
    Buffer,
}

impl ParamKind {
    /// The kind of the tensor `name`: batch norm's `running_mean` and `running_var` are
    /// buffers, as torchvision registers them.
    pub fn of(name: &str) -> Self {
        if name.ends_with("running_mean") || name.ends_with("running_var") {
            ParamKind::Buffer
        } else {
            ParamKind::Trainable
        }
    }
}

#[derive(Clone, Debug)]
struct Entry {
    name: String,
    var: Var,
    kind: ParamKind,
}

/// What a [`ParamStore`] holds behind its lock.
#[derive(Debug)]
struct Store {
    entries: Vec<Entry>,
    index: HashMap<String, usize>,
    rng: crate::rng::Rng,
    batches_tracked: i64,
    /// While loading a file: the file's tensors, the only source of new tensors.
    source: Option<HashMap<String, Tensor>>,
    /// The first tensor the source lacked or held in another shape.
    failure: Option<ClassifyError>,
}

/// The named tensors of a network, in creation order.
///
/// Clones share the tensors (a classifier taken from a trainer reads the trainer's weights),
/// as candle-nn's `VarMap` clones do.
///
/// # Examples
/// A store as the backend of a candle-nn `VarBuilder`: a tensor is created on first request,
/// from the store's seed, and found again by its path.
/// ```
/// use vern_classify::ParamStore;
/// use vern_classify::candle_core::Device;
/// let ps = ParamStore::new(&Device::Cpu, 7);
/// let vb = ps.var_builder();
/// let w = vb.pp("embedding").get_with_hints((4, 8), "weight", candle_nn::Init::Randn { mean: 0.0, stdev: 0.1 })?;
/// assert_eq!(ps.names()[0].0, "embedding.weight");
/// let kept = ps.tensor("embedding.weight").ok_or("the store keeps it")?;
/// assert_eq!(kept.to_vec2::<f32>()?, w.to_vec2::<f32>()?);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Debug)]
pub struct ParamStore {
    device: Device,
    store: Arc<Mutex<Store>>,
}

impl ParamStore {
    /// An empty store on `device`; new tensors are initialised from `seed`.
    pub fn new(device: &Device, seed: u64) -> Self {
        Self {
            device: device.clone(),
            store: Arc::new(Mutex::new(Store {
                entries: Vec::new(),
                index: HashMap::new(),
                rng: crate::rng::Rng::new(seed),
                batches_tracked: 0,
                source: None,
                failure: None,
            })),
        }
    }

    /// A store that takes every tensor a network asks for from `tensors` (a file's, as
    /// [`read_safetensors`] reads them), creating none: a tensor the file lacks or holds in
    /// another shape fails the network's construction, before anything of the network's size
    /// is allocated. Call [`ParamStore::end_load`] once the network is built.
    pub fn from_tensors(device: &Device, tensors: HashMap<String, Tensor>) -> Self {
        let ps = Self::new(device, 0);
        {
            let mut store = ps.lock();
            if let Some(v) = tensors
                .iter()
                .find(|(k, _)| k.ends_with("num_batches_tracked"))
                .and_then(|(_, t)| {
                    t.to_dtype(DType::I64)
                        .and_then(|t| t.to_scalar::<i64>())
                        .ok()
                })
            {
                store.batches_tracked = v;
            }
            store.source = Some(tensors);
        }
        ps
    }

    /// Ends a load begun by [`ParamStore::from_tensors`]: new tensors are created from the
    /// seed again. Returns the first tensor the file lacked or held in another shape, as
    /// [`ClassifyError::MissingTensor`] or [`ClassifyError::ShapeMismatch`].
    pub fn end_load(&self) -> Option<ClassifyError> {
        let mut store = self.lock();
        store.source = None;
        store.failure.take()
    }

    /// The device.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// A candle-nn `VarBuilder` over this store, at the root path: the layers of
    /// [`MobileNetV3::new`](crate::MobileNetV3::new) and
    /// [`EmbeddingNet::new`](crate::EmbeddingNet::new) create or reuse their tensors here.
    pub fn var_builder(&self) -> VarBuilder<'static> {
        VarBuilder::from_backend(Box::new(self.clone()), DType::F32, self.device.clone())
    }

    fn lock(&self) -> MutexGuard<'_, Store> {
        // A panic elsewhere while holding the lock leaves the tensors as they were.
        self.store.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The trainable tensors, with their names, in creation order.
    pub fn trainable(&self) -> Vec<(String, Var)> {
        self.lock()
            .entries
            .iter()
            .filter(|e| e.kind == ParamKind::Trainable)
            .map(|e| (e.name.clone(), e.var.clone()))
            .collect()
    }

    /// Every tensor's name, shape and kind, in creation order.
    pub fn names(&self) -> Vec<(String, Vec<usize>, ParamKind)> {
        self.lock()
            .entries
            .iter()
            .map(|e| (e.name.clone(), e.var.dims().to_vec(), e.kind))
            .collect()
    }

    /// The tensor `name`, if the store has it.
    pub fn tensor(&self, name: &str) -> Option<Tensor> {
        let store = self.lock();
        store
            .index
            .get(name)
            .map(|&i| store.entries[i].var.as_tensor().clone())
    }

    /// Number of trainable scalars.
    pub fn parameter_count(&self) -> usize {
        self.lock()
            .entries
            .iter()
            .filter(|e| e.kind == ParamKind::Trainable)
            .map(|e| e.var.elem_count())
            .sum()
    }

    /// Training steps taken (written as batch norm's `num_batches_tracked`).
    pub fn batches_tracked(&self) -> i64 {
        self.lock().batches_tracked
    }

    /// Counts one training step.
    pub(crate) fn count_batch(&self) {
        self.lock().batches_tracked += 1;
    }

    /// Sets every tensor whose name starts with `prefix` from `tensors` (keys without the
    /// prefix's part removed). Returns the keys of `tensors` that were not used.
    ///
    /// # Errors
    /// [`ClassifyError::MissingTensor`] naming the first tensor the file lacks and its
    /// shape; [`ClassifyError::ShapeMismatch`] naming both shapes. Nothing is changed on
    /// error.
    pub fn load_from(
        &mut self,
        tensors: &HashMap<String, Tensor>,
        prefix: &str,
    ) -> Result<Vec<String>> {
        let mut store = self.lock();
        let mut plan = Vec::new();
        for (i, e) in store.entries.iter().enumerate() {
            if !e.name.starts_with(prefix) {
                continue;
            }
            let t = tensors
                .get(&e.name)
                .ok_or_else(|| ClassifyError::MissingTensor {
                    name: e.name.clone(),
                    expected: e.var.dims().to_vec(),
                })?;
            if t.dims() != e.var.dims() {
                return Err(ClassifyError::ShapeMismatch {
                    name: e.name.clone(),
                    expected: e.var.dims().to_vec(),
                    got: t.dims().to_vec(),
                });
            }
            plan.push((i, t));
        }
        for (i, t) in plan {
            let t = t.to_dtype(DType::F32)?.to_device(&self.device)?;
            store.entries[i].var.set(&t)?;
        }
        if let Some(t) = tensors.keys().find(|k| k.ends_with("num_batches_tracked"))
            && let Ok(v) = tensors[t]
                .to_dtype(DType::I64)
                .and_then(|t| t.to_scalar::<i64>())
        {
            store.batches_tracked = v;
        }
        let mut unused: Vec<String> = tensors
            .keys()
            .filter(|k| !store.index.contains_key(*k) && !k.ends_with("num_batches_tracked"))
            .cloned()
            .collect();
        unused.sort();
        Ok(unused)
    }

    /// Every tensor by name, with torchvision's `num_batches_tracked` for each batch norm.
    pub fn to_map(&self) -> Result<HashMap<String, Tensor>> {
        let store = self.lock();
        let mut m = HashMap::new();
        for e in &store.entries {
            m.insert(e.name.clone(), e.var.as_tensor().clone());
            if let Some(bn) = e.name.strip_suffix(".running_mean") {
                m.insert(
                    format!("{bn}.num_batches_tracked"),
                    Tensor::new(store.batches_tracked, &Device::Cpu)?,
                );
            }
        }
        Ok(m)
    }
}

impl Store {
    /// Keeps `var` as the tensor `name`; returns it.
    fn push(&mut self, name: &str, var: Var) -> Tensor {
        let index = self.entries.len();
        self.index.insert(name.to_owned(), index);
        let t = var.as_tensor().clone();
        self.entries.push(Entry {
            name: name.to_owned(),
            var,
            kind: ParamKind::of(name),
        });
        t
    }
}

impl SimpleBackend for ParamStore {
    /// The tensor `name`, created as `init` says when new: constants as they are, normal
    /// draws from the store's seed (in creation order, so a run repeats), any other init
    /// by candle-nn. `dtype` and `dev` are the builder's; the store keeps f32 on its device.
    fn get(
        &self,
        shape: Shape,
        name: &str,
        init: Init,
        _dtype: DType,
        _dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let mut store = self.lock();
        if let Some(&i) = store.index.get(name) {
            let t = store.entries[i].var.as_tensor();
            if t.shape() != &shape {
                candle_core::bail!(
                    "tensor {name} is {:?} in the store, asked for as {:?}",
                    t.dims(),
                    shape.dims()
                );
            }
            return Ok(t.clone());
        }
        if let Some(source) = &store.source {
            let failure = match source.get(name) {
                Some(t) if t.shape() == &shape => None,
                Some(t) => Some(ClassifyError::ShapeMismatch {
                    name: name.to_owned(),
                    expected: shape.dims().to_vec(),
                    got: t.dims().to_vec(),
                }),
                None => Some(ClassifyError::MissingTensor {
                    name: name.to_owned(),
                    expected: shape.dims().to_vec(),
                }),
            };
            if let Some(f) = failure {
                let message = f.to_string();
                store.failure.get_or_insert(f);
                candle_core::bail!("{message}");
            }
            let t = source[name].to_dtype(DType::F32)?.to_device(&self.device)?;
            let var = Var::from_tensor(&t)?;
            return Ok(store.push(name, var));
        }
        let n = shape.elem_count();
        let var = match init {
            Init::Const(v) => Var::from_tensor(&Tensor::full(v as f32, shape, &self.device)?)?,
            Init::Randn { mean, stdev } => {
                let (mean, stdev) = (mean as f32, stdev as f32);
                let data: Vec<f32> = (0..n)
                    .map(|_| store.rng.normal() as f32 * stdev + mean)
                    .collect();
                Var::from_tensor(&Tensor::from_vec(data, shape, &self.device)?)?
            }
            other => other.var(shape, DType::F32, &self.device)?,
        };
        Ok(store.push(name, var))
    }

    fn get_unchecked(
        &self,
        name: &str,
        _dtype: DType,
        _dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let store = self.lock();
        match store.index.get(name) {
            Some(&i) => Ok(store.entries[i].var.as_tensor().clone()),
            None => Err(candle_core::Error::CannotFindTensor {
                path: name.to_owned(),
            }),
        }
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.lock().index.contains_key(name)
    }
}

/// The tensor `name` of `shape` under `vb`'s path, as a variable: a layer's weight, bias or
/// running statistic. From a [`ParamStore`] it is the store's own variable; from another
/// builder (a safetensors file) a copy that inference reads and training may change.
pub(crate) fn var(vb: &VarBuilder<'_>, shape: &[usize], name: &str, init: Init) -> Result<Var> {
    Ok(Var::from_tensor(&vb.get_with_hints(shape, name, init)?)?)
}

/// The largest weights file [`read_safetensors`] reads: 512 MiB, twenty times
/// MobileNetV3-Large's f32 weights.
pub const MAX_WEIGHTS_BYTES: u64 = 512 << 20;

/// Reads every tensor of a safetensors file onto `device`.
///
/// # Errors
/// [`ClassifyError::Io`] for a file that cannot be read; [`ClassifyError::WeightsFile`] for
/// one over [`MAX_WEIGHTS_BYTES`] (refused before it is read) or not safetensors (truncated,
/// another format).
pub fn read_safetensors(path: &Path, device: &Device) -> Result<HashMap<String, Tensor>> {
    use std::io::Read;
    let io = |source| ClassifyError::Io {
        path: path.to_owned(),
        source,
    };
    let too_large = |n: u64| ClassifyError::WeightsFile {
        path: path.to_owned(),
        reason: format!("{n} bytes, more than the {MAX_WEIGHTS_BYTES} a weights file may hold"),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    if len > MAX_WEIGHTS_BYTES {
        return Err(too_large(len));
    }
    // The length read, not the one stated: a file may grow, or be a device.
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(MAX_WEIGHTS_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_WEIGHTS_BYTES {
        return Err(too_large(bytes.len() as u64));
    }
    candle_core::safetensors::load_buffer(&bytes, device).map_err(|e| ClassifyError::WeightsFile {
        path: path.to_owned(),
        reason: e.to_string(),
    })
}

/// Checks every floating-point tensor of `tensors` holds finite values only, and every
/// batch-norm running variance is non-negative; names are checked in order, so the error is
/// the same on every run.
///
/// # Errors
/// [`ClassifyError::BadTensorValue`] naming the tensor, the index and the value.
pub fn check_values(tensors: &HashMap<String, Tensor>) -> Result<()> {
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    for name in names {
        let t = &tensors[name];
        if !t.dtype().is_float() {
            continue;
        }
        let values = t.flatten_all()?.to_dtype(DType::F32)?.to_vec1::<f32>()?;
        let variance = name.ends_with("running_var");
        let bad = values
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || (variance && **v < 0.0));
        if let Some((index, &value)) = bad {
            return Err(ClassifyError::BadTensorValue {
                name: name.clone(),
                index,
                value,
                reason: if value.is_finite() {
                    "a running variance cannot be negative"
                } else {
                    "every value must be finite"
                },
            });
        }
    }
    Ok(())
}

/// Writes `tensors` to a safetensors file.
///
/// # Errors
/// [`ClassifyError::WeightsFile`] when it cannot be written.
pub fn write_safetensors(path: &Path, tensors: &HashMap<String, Tensor>) -> Result<()> {
    candle_core::safetensors::save(tensors, path).map_err(|e| ClassifyError::WeightsFile {
        path: path.to_owned(),
        reason: e.to_string(),
    })
}
