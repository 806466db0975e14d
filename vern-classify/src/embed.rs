//! The siamese embedding: MobileNetV3's pooled features, a linear projection to `D`
//! dimensions, L2 normalisation; and the contrastive loss of the design.

use candle_core::{D, Tensor};

use crate::error::{ClassifyError, Result};
use crate::net::{Linear, MobileNetConfig, MobileNetV3, l2_normalize};
use candle_nn::VarBuilder;

/// The embedding network's configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmbeddingConfig {
    /// The backbone (its `num_classes` is ignored: the embedding uses no head). Default:
    /// Small at width 0.5, batch-norm momentum 0.1.
    pub backbone: MobileNetConfig,
    /// Embedding dimension `D` (default 64).
    pub dim: usize,
    /// Square input size, px (default 64; the paper's images are larger, 224 is
    /// MobileNetV3's usual size).
    pub input_size: usize,
}

impl EmbeddingConfig {
    /// The largest embedding dimension `D`.
    pub const MAX_DIM: usize = 4096;
    /// The largest input size, px (a 1024 x 1024 tile is 12 MiB of f32 a tile).
    pub const MAX_INPUT_SIZE: usize = 1024;

    /// Checks the dimension and the input size (the backbone's width is checked when its
    /// layout is built).
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] for a `dim` outside `1..=`[`Self::MAX_DIM`] or an
    /// `input_size` outside `8..=`[`Self::MAX_INPUT_SIZE`].
    pub fn validate(&self) -> Result<()> {
        let bounded = |field, v: usize, ok: bool, reason| {
            if ok {
                Ok(())
            } else {
                Err(ClassifyError::from(vern_core::ConfigViolation::new(
                    field, v as f64, reason,
                )))
            }
        };
        let (d, s) = (self.dim, self.input_size);
        bounded(
            "dim",
            d,
            (1..=Self::MAX_DIM).contains(&d),
            "must lie in 1..=4096",
        )?;
        bounded(
            "input_size",
            s,
            (8..=Self::MAX_INPUT_SIZE).contains(&s),
            "must lie in 8..=1024",
        )
    }
}

impl Default for EmbeddingConfig {
    fn default() -> Self {
        Self {
            backbone: MobileNetConfig {
                width: 0.5,
                bn_momentum: 0.1,
                ..MobileNetConfig::default()
            },
            dim: 64,
            input_size: 64,
        }
    }
}

/// One network applied to both images of a pair: `f(x) = normalize(W pool(backbone(x)) + b)`.
///
/// Its tensors are the backbone's, under torchvision's names (`features.N...`), and the
/// projection's, `embedding.weight` and `embedding.bias`.
#[derive(Clone, Debug)]
pub struct EmbeddingNet {
    config: EmbeddingConfig,
    backbone: MobileNetV3,
    proj: Linear,
}

impl EmbeddingNet {
    /// Builds the network from `vb` (a [`ParamStore`](crate::ParamStore)'s builder, or any
    /// candle-nn builder holding its tensors).
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] as [`EmbeddingConfig::validate`], or for a bad
    /// backbone.
    pub fn new(config: EmbeddingConfig, vb: VarBuilder<'_>) -> Result<Self> {
        config.validate()?;
        let backbone = MobileNetV3::new(
            MobileNetConfig {
                num_classes: None,
                ..config.backbone
            },
            vb.clone(),
        )?;
        let fd = backbone.feature_dim();
        let std = (1.0 / fd as f64).sqrt() as f32;
        let proj = Linear::new(vb.pp("embedding"), fd, config.dim, std)?;
        Ok(Self {
            config,
            backbone,
            proj,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EmbeddingConfig {
        &self.config
    }

    /// The backbone.
    pub fn backbone(&self) -> &MobileNetV3 {
        &self.backbone
    }

    /// Unit-length embeddings `[N, D]` of a batch `[N, 3, S, S]`.
    ///
    /// # Errors
    /// As [`MobileNetV3::forward`].
    pub fn embed(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let f = self.backbone.forward(x, train)?.features;
        l2_normalize(&self.proj.forward(&f)?)
    }
}

/// Euclidean distances between the rows of `a` and `b` (`[N, D]` each): `[N]`, in `[0, 2]`
/// for unit vectors. A tiny epsilon keeps the gradient finite at 0.
pub fn pair_distance(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    Ok(((a - b)?.sqr()?.sum(D::Minus1)? + 1e-12)?.sqrt()?)
}

/// The contrastive loss `mean(y d^2 + (1 - y) max(margin - d, 0)^2)` of distances `d` and
/// labels `y` (1 for a pair of one class, 0 otherwise).
///
/// # Examples
/// ```
/// use candle_core::{Device, Tensor};
/// let d = Tensor::new(&[0.5f32, 0.5], &Device::Cpu)?;
/// let y = Tensor::new(&[1f32, 0.], &Device::Cpu)?;
/// // (0.25 + (1 - 0.5)^2) / 2
/// let j = vern_classify::contrastive_loss(&d, &y, 1.0)?.to_scalar::<f32>()?;
/// assert!((j - 0.25).abs() < 1e-6);
/// # Ok::<(), vern_classify::ClassifyError>(())
/// ```
///
/// # Errors
/// candle's, for tensors of different shapes.
pub fn contrastive_loss(d: &Tensor, y: &Tensor, margin: f64) -> Result<Tensor> {
    let same = (y * d.sqr()?)?;
    let gap = (d.neg()? + margin)?.relu()?.sqr()?;
    let diff = (y.neg()? + 1.0)?.mul(&gap)?;
    Ok((same + diff)?.mean_all()?)
}
