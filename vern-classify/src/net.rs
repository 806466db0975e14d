//! MobileNetV3 on candle, laid out and named as torchvision's `mobilenet_v3_small` and
//! `mobilenet_v3_large` (`features.N.block.M...`, `classifier.K...`).

use candle_core::{D, Tensor, Var};
use candle_nn::{Init, VarBuilder};

use crate::arch::{Arch, BlockSpec, Layout};
use crate::error::{ClassifyError, Result};
use crate::ops;
use crate::params::var;

/// torchvision's batch-norm epsilon for MobileNetV3.
pub const BN_EPS: f64 = 1e-3;
/// torchvision's batch-norm momentum for MobileNetV3 (PyTorch's convention: the weight of
/// the new batch's statistic), the default of [`MobileNetConfig::bn_momentum`].
pub const BN_MOMENTUM: f64 = 0.01;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Act {
    None,
    Relu,
    HardSwish,
}

impl Act {
    fn apply(self, x: &Tensor) -> Result<Tensor> {
        Ok(match self {
            Act::None => x.clone(),
            Act::Relu => x.relu()?,
            Act::HardSwish => ops::hard_swish(x)?,
        })
    }
}

/// A 2D convolution without bias (the convolutions of Conv2dNormActivation), or with one
/// (the squeeze-and-excitation's).
#[derive(Clone, Debug)]
pub(crate) struct Conv {
    w: Var,
    b: Option<Var>,
    stride: usize,
    pad: usize,
    groups: usize,
    cout: usize,
}

impl Conv {
    fn new(
        vb: VarBuilder<'_>,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        groups: usize,
        bias: bool,
    ) -> Result<Self> {
        // torchvision: kaiming_normal_(mode="fan_out"), fan_out = cout * k * k.
        let stdev = (2.0 / (cout * k * k) as f64).sqrt() as f32 as f64;
        let w = var(
            &vb,
            &[cout, cin / groups, k, k],
            "weight",
            Init::Randn { mean: 0.0, stdev },
        )?;
        let b = if bias {
            Some(var(&vb, &[cout], "bias", Init::Const(0.0))?)
        } else {
            None
        };
        Ok(Self {
            w,
            b,
            stride,
            pad: (k - 1) / 2,
            groups,
            cout,
        })
    }

    /// A depthwise convolution: a group a channel, one input channel a group.
    fn is_depthwise(&self) -> bool {
        self.groups > 1
            && self.w.as_tensor().dim(1).is_ok_and(|c| c == 1)
            && self.groups == self.cout
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let w = self.w.as_tensor();
        let k = w.dim(2)?;
        let y = if self.is_depthwise() {
            ops::depthwise_conv2d(x, w, self.stride, self.pad)?
        } else if k == 1 && self.stride == 1 && self.groups == 1 {
            ops::pointwise_conv(x, w, train)?
        } else if self.groups == 1 {
            ops::dense_conv2d(x, w, self.stride, self.pad)?
        } else {
            x.conv2d(w, self.pad, self.stride, 1, self.groups)?
        };
        Ok(match &self.b {
            Some(b) => y.broadcast_add(&b.as_tensor().reshape((1, self.cout, 1, 1))?)?,
            None => y,
        })
    }
}

/// Batch norm with running statistics, as PyTorch computes them.
#[derive(Clone, Debug)]
pub(crate) struct BatchNorm {
    weight: Var,
    bias: Var,
    mean: Var,
    var: Var,
    c: usize,
    momentum: f64,
}

impl BatchNorm {
    fn new(vb: VarBuilder<'_>, c: usize, momentum: f64) -> Result<Self> {
        Ok(Self {
            weight: var(&vb, &[c], "weight", Init::Const(1.0))?,
            bias: var(&vb, &[c], "bias", Init::Const(0.0))?,
            mean: var(&vb, &[c], "running_mean", Init::Const(0.0))?,
            var: var(&vb, &[c], "running_var", Init::Const(1.0))?,
            c,
            momentum,
        })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let shape = (1, self.c, 1, 1);
        let w = self.weight.as_tensor().reshape(shape)?;
        let b = self.bias.as_tensor().reshape(shape)?;
        if train {
            let (n, _, h, wd) = x.dims4()?;
            let count = (n * h * wd) as f64;
            let m = self.momentum;
            let unbias = if count > 1.0 {
                count / (count - 1.0)
            } else {
                1.0
            };
            let stats: ops::BatchStats = Default::default();
            if let Some(y) = ops::batch_norm_train(
                x,
                self.weight.as_tensor(),
                self.bias.as_tensor(),
                BN_EPS,
                &stats,
            )? {
                if let Some((mean, var)) = stats.lock().ok().and_then(|s| s.clone()) {
                    let dev = x.device();
                    let mean = Tensor::from_vec(mean, self.c, dev)?;
                    let var = Tensor::from_vec(var, self.c, dev)?;
                    self.mean
                        .set(&((self.mean.as_tensor() * (1.0 - m))? + (mean * m)?)?)?;
                    self.var
                        .set(&((self.var.as_tensor() * (1.0 - m))? + (var * (m * unbias))?)?)?;
                }
                return Ok(y);
            }
            let mean = x.mean_keepdim((0, 2, 3))?;
            let centred = x.broadcast_sub(&mean)?;
            let var = centred.sqr()?.mean_keepdim((0, 2, 3))?;
            // Running statistics: PyTorch keeps the unbiased variance.
            let m = self.momentum;
            let unbias = if count > 1.0 {
                count / (count - 1.0)
            } else {
                1.0
            };
            let new_mean =
                ((self.mean.as_tensor() * (1.0 - m))? + (mean.detach().flatten_all()? * m)?)?;
            let new_var = ((self.var.as_tensor() * (1.0 - m))?
                + (var.detach().flatten_all()? * (m * unbias))?)?;
            self.mean.set(&new_mean)?;
            self.var.set(&new_var)?;
            let inv = (var + BN_EPS)?.sqrt()?.recip()?;
            Ok(centred
                .broadcast_mul(&inv)?
                .broadcast_mul(&w)?
                .broadcast_add(&b)?)
        } else {
            let (scale, shift) = self.folded()?;
            Ok(x.broadcast_mul(&scale.reshape(shape)?)?
                .broadcast_add(&shift.reshape(shape)?)?)
        }
    }

    /// Evaluation mode folded into `y = post(x * scale + shift)` per channel, as plain values
    /// (six tensor operations on a few hundred values cost more than the arithmetic).
    fn affine(&self, post: ops::Post) -> Result<ops::Affine> {
        let v = |t: &Var| {
            t.as_tensor()
                .to_dtype(candle_core::DType::F32)?
                .to_vec1::<f32>()
        };
        let (g, b, m, var) = (
            v(&self.weight)?,
            v(&self.bias)?,
            v(&self.mean)?,
            v(&self.var)?,
        );
        let scale: Vec<f32> = g
            .iter()
            .zip(&var)
            .map(|(g, v)| g / (v + BN_EPS as f32).sqrt())
            .collect();
        let shift = b
            .iter()
            .zip(&m)
            .zip(&scale)
            .map(|((b, m), k)| b - m * k)
            .collect();
        Ok(ops::Affine { scale, shift, post })
    }

    /// Evaluation mode folded into `y = x * scale + shift` per channel.
    fn folded(&self) -> Result<(Tensor, Tensor)> {
        let scale = (self.var.as_tensor() + BN_EPS)?.sqrt()?.recip()?;
        let scale = (scale * self.weight.as_tensor())?;
        let shift = (self.bias.as_tensor() - (self.mean.as_tensor() * &scale)?)?;
        Ok((scale, shift))
    }
}

/// torchvision's Conv2dNormActivation: convolution, batch norm, activation.
#[derive(Clone, Debug)]
pub(crate) struct ConvBnAct {
    conv: Conv,
    bn: BatchNorm,
    act: Act,
}

impl ConvBnAct {
    #[allow(clippy::too_many_arguments)]
    fn new(
        vb: VarBuilder<'_>,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        groups: usize,
        act: Act,
        momentum: f64,
    ) -> Result<Self> {
        Ok(Self {
            conv: Conv::new(vb.pp(0), cin, cout, k, stride, groups, false)?,
            bn: BatchNorm::new(vb.pp(1), cout, momentum)?,
            act,
        })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let y = if !train && x.device().is_cpu() {
            // Inference on the CPU: batch norm and the activation in the pass that writes
            // the convolution's output.
            let post = match self.act {
                Act::None => ops::Post::None,
                Act::Relu => ops::Post::Relu,
                Act::HardSwish => ops::Post::HardSwish,
            };
            let affine = self.bn.affine(post)?;
            if self.conv.is_depthwise() {
                let w = self.conv.w.as_tensor();
                let (s, p) = (self.conv.stride, self.conv.pad);
                if let Some(y) = ops::depthwise_affine(x, w, s, p, &affine)? {
                    return Ok(y);
                }
            }
            let y = self.conv.forward(x, train)?;
            if ops::apply_affine(&y, &affine)? {
                return Ok(y);
            }
            y
        } else {
            self.conv.forward(x, train)?
        };
        let y = self.bn.forward(&y, train)?;
        self.act.apply(&y)
    }
}

/// Squeeze-and-excitation with a hard-sigmoid gate.
#[derive(Clone, Debug)]
struct SqueezeExcite {
    fc1: Conv,
    fc2: Conv,
}

impl SqueezeExcite {
    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let s = x.mean_keepdim((2, 3))?;
        let s = self.fc1.forward(&s, train)?.relu()?;
        let s = ops::hard_sigmoid(&self.fc2.forward(&s, train)?)?;
        Ok(x.broadcast_mul(&s)?)
    }
}

#[derive(Clone, Debug)]
struct InvertedResidual {
    expand: Option<ConvBnAct>,
    depthwise: ConvBnAct,
    se: Option<SqueezeExcite>,
    project: ConvBnAct,
    residual: bool,
}

impl InvertedResidual {
    fn new(vb: VarBuilder<'_>, s: &BlockSpec, m: f64) -> Result<Self> {
        let act = if s.hard_swish {
            Act::HardSwish
        } else {
            Act::Relu
        };
        // torchvision numbers the block's layers in order: expand (when there is one),
        // depthwise, squeeze-and-excite (when there is one), project.
        let block = vb.pp("block");
        let mut k = 0;
        let mut next = || {
            k += 1;
            block.pp(k - 1)
        };
        let expand = if s.expanded != s.input {
            Some(ConvBnAct::new(
                next(),
                s.input,
                s.expanded,
                1,
                1,
                1,
                act,
                m,
            )?)
        } else {
            None
        };
        let depthwise = ConvBnAct::new(
            next(),
            s.expanded,
            s.expanded,
            s.kernel,
            s.stride,
            s.expanded,
            act,
            m,
        )?;
        let se = if s.se {
            let n = next();
            let sq = s.squeeze();
            Some(SqueezeExcite {
                fc1: Conv::new(n.pp("fc1"), s.expanded, sq, 1, 1, 1, true)?,
                fc2: Conv::new(n.pp("fc2"), sq, s.expanded, 1, 1, 1, true)?,
            })
        } else {
            None
        };
        let project = ConvBnAct::new(next(), s.expanded, s.output, 1, 1, 1, Act::None, m)?;
        Ok(Self {
            expand,
            depthwise,
            se,
            project,
            residual: s.residual(),
        })
    }

    fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let mut y = match &self.expand {
            Some(e) => e.forward(x, train)?,
            None => x.clone(),
        };
        y = self.depthwise.forward(&y, train)?;
        if let Some(se) = &self.se {
            y = se.forward(&y, train)?;
        }
        y = self.project.forward(&y, train)?;
        Ok(if self.residual { (y + x)? } else { y })
    }
}

/// A linear layer `y = x W^T + b` (PyTorch's layout of `W`: `[out, in]`).
#[derive(Clone, Debug)]
pub(crate) struct Linear {
    w: Var,
    b: Var,
}

impl Linear {
    pub(crate) fn new(vb: VarBuilder<'_>, cin: usize, cout: usize, std: f32) -> Result<Self> {
        let stdev = std as f64;
        Ok(Self {
            w: var(
                &vb,
                &[cout, cin],
                "weight",
                Init::Randn { mean: 0.0, stdev },
            )?,
            b: var(&vb, &[cout], "bias", Init::Const(0.0))?,
        })
    }

    pub(crate) fn forward(&self, x: &Tensor) -> Result<Tensor> {
        Ok(x.matmul(&self.w.as_tensor().t()?)?
            .broadcast_add(self.b.as_tensor())?)
    }
}

/// The network's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MobileNetConfig {
    /// Small or Large.
    pub arch: Arch,
    /// Width multiplier (torchvision's `width_mult`; default 1).
    pub width: f64,
    /// Classes of the classifier head (`classifier.0`, `classifier.3`), or `None` for the
    /// backbone alone (default `None`).
    pub num_classes: Option<usize>,
    /// Batch norm's momentum in training mode (default [`BN_MOMENTUM`], torchvision's 0.01,
    /// made for long ImageNet runs; a few hundred steps want 0.1).
    pub bn_momentum: f64,
}

impl Default for MobileNetConfig {
    fn default() -> Self {
        Self {
            arch: Arch::Small,
            width: 1.0,
            num_classes: None,
            bn_momentum: BN_MOMENTUM,
        }
    }
}

/// The network's outputs for a batch.
#[derive(Clone, Debug)]
pub struct MobileNetOutput {
    /// Pooled backbone features, `[N, last_conv]` (torchvision's input to `classifier`).
    pub features: Tensor,
    /// Logits `[N, classes]`, when the network has a head.
    pub logits: Option<Tensor>,
}

/// MobileNetV3, any width, any input size.
#[derive(Clone, Debug)]
pub struct MobileNetV3 {
    config: MobileNetConfig,
    layout: Layout,
    stem: ConvBnAct,
    blocks: Vec<InvertedResidual>,
    last: ConvBnAct,
    head: Option<(Linear, Linear)>,
}

impl MobileNetV3 {
    /// Builds the network, taking its tensors from `vb` under torchvision's names
    /// (`features.N...`, `classifier.K...` below `vb`'s path): from a
    /// [`ParamStore`](crate::ParamStore)'s builder (created on first use, seeded), or from
    /// any candle-nn builder, such as a converted torchvision checkpoint read with
    /// `VarBuilder::from_mmaped_safetensors`.
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] for a bad width or zero classes;
    /// [`ClassifyError::Candle`] for a tensor the builder lacks or holds in another shape.
    ///
    /// # Examples
    /// ```
    /// use vern_classify::{Arch, MobileNetConfig, MobileNetV3, ParamStore};
    /// use vern_classify::candle_core::{DType, Device, Tensor};
    /// let config = MobileNetConfig { arch: Arch::Small, width: 0.25, num_classes: Some(10), ..MobileNetConfig::default() };
    /// // Seeded weights in a store ...
    /// let ps = ParamStore::new(&Device::Cpu, 1);
    /// let net = MobileNetV3::new(config, ps.var_builder())?;
    /// // ... or the same tensors from any candle-nn builder.
    /// let vb = candle_nn::VarBuilder::from_tensors(ps.to_map()?, DType::F32, &Device::Cpu);
    /// let copy = MobileNetV3::new(config, vb)?;
    /// let x = Tensor::ones((1, 3, 32, 32), DType::F32, &Device::Cpu)?;
    /// let (a, b) = (net.forward(&x, false)?, copy.forward(&x, false)?);
    /// let logits = |o: vern_classify::MobileNetOutput| o.logits.ok_or("a head gives logits");
    /// assert_eq!(logits(a)?.to_vec2::<f32>()?, logits(b)?.to_vec2::<f32>()?);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn new(config: MobileNetConfig, vb: VarBuilder<'_>) -> Result<Self> {
        let layout = Layout::new(config.arch, config.width)?;
        if config.num_classes == Some(0) {
            return Err(ClassifyError::from(vern_core::ConfigViolation::new(
                "num_classes",
                0.0,
                "must be at least 1",
            )));
        }
        let m = config.bn_momentum;
        if !(0.0..=1.0).contains(&m) {
            return Err(ClassifyError::from(vern_core::ConfigViolation::new(
                "bn_momentum",
                m,
                "must lie in [0, 1]",
            )));
        }
        let features = vb.pp("features");
        let f = |i: usize| features.pp(i);
        let stem = ConvBnAct::new(f(0), 3, layout.stem, 3, 2, 1, Act::HardSwish, m)?;
        let mut blocks = Vec::with_capacity(layout.blocks.len());
        for (i, s) in layout.blocks.iter().enumerate() {
            blocks.push(InvertedResidual::new(f(i + 1), s, m)?);
        }
        let last_in = layout.blocks.last().map_or(layout.stem, |b| b.output);
        let last = ConvBnAct::new(
            f(layout.blocks.len() + 1),
            last_in,
            layout.last_conv,
            1,
            1,
            1,
            Act::HardSwish,
            m,
        )?;
        let head = match config.num_classes {
            Some(n) => {
                let c = vb.pp("classifier");
                Some((
                    Linear::new(c.pp(0), layout.last_conv, layout.last_channel, 0.01)?,
                    Linear::new(c.pp(3), layout.last_channel, n, 0.01)?,
                ))
            }
            None => None,
        };
        Ok(Self {
            config,
            layout,
            stem,
            blocks,
            last,
            head,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MobileNetConfig {
        &self.config
    }

    /// The channel layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Width of the pooled features.
    pub fn feature_dim(&self) -> usize {
        self.layout.last_conv
    }

    /// Runs the network on `x` (`[N, 3, H, W]`, float, normalised), in training mode (batch
    /// statistics, running statistics updated; dropout is not applied, so that training
    /// steps repeat exactly) or evaluation mode.
    ///
    /// # Errors
    /// [`ClassifyError::Input`] for a tensor that is not `[N, 3, H, W]` with `N, H, W >= 1`
    /// (in training mode, batch norm also needs more than one value a channel); candle's
    /// errors otherwise.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<MobileNetOutput> {
        let dims = x.dims();
        if dims.len() != 4 || dims[1] != 3 || dims.contains(&0) {
            return Err(ClassifyError::Input(format!(
                "expected [N, 3, H, W] with N, H, W >= 1, got {dims:?}"
            )));
        }
        let mut y = self.stem.forward(x, train)?;
        for b in &self.blocks {
            y = b.forward(&y, train)?;
        }
        y = self.last.forward(&y, train)?;
        let features = y.mean((2, 3))?;
        let logits = match &self.head {
            Some((a, b)) => {
                let h = ops::hard_swish(&a.forward(&features)?)?;
                Some(b.forward(&h)?)
            }
            None => None,
        };
        Ok(MobileNetOutput { features, logits })
    }
}

/// L2-normalises the rows of `x` (`[N, D]`).
pub(crate) fn l2_normalize(x: &Tensor) -> Result<Tensor> {
    let n = (x.sqr()?.sum_keepdim(D::Minus1)? + 1e-12)?.sqrt()?;
    Ok(x.broadcast_div(&n)?)
}
