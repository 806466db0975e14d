//! The network's named tensors: trainable parameters and batch-norm buffers, under
//! torchvision's state_dict names, loaded from and saved to safetensors.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};

use crate::error::{ClassifyError, Result};

/// Whether the optimiser updates a tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    /// A weight or bias.
    Trainable,
    /// A running statistic of batch norm (updated in training mode, not by the optimiser).
    Buffer,
}

#[derive(Clone, Debug)]
struct Entry {
    name: String,
    var: Var,
    kind: ParamKind,
}

/// How a new tensor is filled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Init {
    /// Every element `v`.
    Const(f32),
    /// Normal with mean 0 and this standard deviation.
    Normal(f32),
}

/// The named tensors of a network, in creation order.
#[derive(Clone, Debug)]
pub struct ParamStore {
    device: Device,
    entries: Vec<Entry>,
    index: HashMap<String, usize>,
    rng: crate::rng::Rng,
    /// Training steps taken (written as batch norm's `num_batches_tracked`).
    pub batches_tracked: i64,
}

impl ParamStore {
    /// An empty store on `device`; new tensors are initialised from `seed`.
    pub fn new(device: &Device, seed: u64) -> Self {
        Self {
            device: device.clone(),
            entries: Vec::new(),
            index: HashMap::new(),
            rng: crate::rng::Rng::new(seed),
            batches_tracked: 0,
        }
    }

    /// The device.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The tensor `name` of `shape`, created with `init` when new.
    pub(crate) fn get(
        &mut self,
        name: &str,
        shape: &[usize],
        init: Init,
        kind: ParamKind,
    ) -> Result<Var> {
        if let Some(&i) = self.index.get(name) {
            return Ok(self.entries[i].var.clone());
        }
        let n: usize = shape.iter().product();
        let data: Vec<f32> = match init {
            Init::Const(v) => vec![v; n],
            Init::Normal(std) => (0..n).map(|_| self.rng.normal() as f32 * std).collect(),
        };
        let var = Var::from_tensor(&Tensor::from_vec(data, shape, &self.device)?)?;
        self.index.insert(name.to_owned(), self.entries.len());
        self.entries.push(Entry {
            name: name.to_owned(),
            var: var.clone(),
            kind,
        });
        Ok(var)
    }

    /// The trainable tensors, with their names, in creation order.
    pub fn trainable(&self) -> Vec<(String, Var)> {
        self.entries
            .iter()
            .filter(|e| e.kind == ParamKind::Trainable)
            .map(|e| (e.name.clone(), e.var.clone()))
            .collect()
    }

    /// Every tensor's name, shape and kind, in creation order.
    pub fn names(&self) -> Vec<(String, Vec<usize>, ParamKind)> {
        self.entries
            .iter()
            .map(|e| (e.name.clone(), e.var.dims().to_vec(), e.kind))
            .collect()
    }

    /// The tensor `name`, if the store has it.
    pub fn tensor(&self, name: &str) -> Option<Tensor> {
        self.index
            .get(name)
            .map(|&i| self.entries[i].var.as_tensor().clone())
    }

    /// Number of trainable scalars.
    pub fn parameter_count(&self) -> usize {
        self.entries
            .iter()
            .filter(|e| e.kind == ParamKind::Trainable)
            .map(|e| e.var.elem_count())
            .sum()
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
        let mut plan = Vec::new();
        for (i, e) in self.entries.iter().enumerate() {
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
            self.entries[i].var.set(&t)?;
        }
        if let Some(t) = tensors.keys().find(|k| k.ends_with("num_batches_tracked")) {
            if let Ok(v) = tensors[t]
                .to_dtype(DType::I64)
                .and_then(|t| t.to_scalar::<i64>())
            {
                self.batches_tracked = v;
            }
        }
        let mut unused: Vec<String> = tensors
            .keys()
            .filter(|k| !self.index.contains_key(*k) && !k.ends_with("num_batches_tracked"))
            .cloned()
            .collect();
        unused.sort();
        Ok(unused)
    }

    /// Every tensor by name, with torchvision's `num_batches_tracked` for each batch norm.
    pub fn to_map(&self) -> Result<HashMap<String, Tensor>> {
        let mut m = HashMap::new();
        for e in &self.entries {
            m.insert(e.name.clone(), e.var.as_tensor().clone());
            if let Some(bn) = e.name.strip_suffix(".running_mean") {
                m.insert(
                    format!("{bn}.num_batches_tracked"),
                    Tensor::new(self.batches_tracked, &Device::Cpu)?,
                );
            }
        }
        Ok(m)
    }
}

/// Reads every tensor of a safetensors file onto `device`.
///
/// # Errors
/// [`ClassifyError::WeightsFile`] for a file that cannot be read or is not safetensors
/// (truncated, another format).
pub fn read_safetensors(path: &Path, device: &Device) -> Result<HashMap<String, Tensor>> {
    let bytes = std::fs::read(path).map_err(|source| ClassifyError::Io {
        path: path.to_owned(),
        source,
    })?;
    candle_core::safetensors::load_buffer(&bytes, device).map_err(|e| ClassifyError::WeightsFile {
        path: path.to_owned(),
        reason: e.to_string(),
    })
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
