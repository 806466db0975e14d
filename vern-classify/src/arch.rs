//! MobileNetV3's layer table, Small and Large, as torchvision builds it.

use crate::error::{ClassifyError, Result};

/// Which MobileNetV3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Arch {
    /// MobileNetV3-Small: 11 inverted residual blocks, 576 channels at the end (width 1).
    Small,
    /// MobileNetV3-Large: 15 inverted residual blocks, 960 channels at the end (width 1).
    Large,
}

impl Arch {
    /// `"small"` or `"large"`.
    pub const fn name(self) -> &'static str {
        match self {
            Arch::Small => "small",
            Arch::Large => "large",
        }
    }

    /// The arch named `s` (`small` or `large`).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "small" | "mobilenet_v3_small" => Some(Arch::Small),
            "large" | "mobilenet_v3_large" => Some(Arch::Large),
            _ => None,
        }
    }
}

/// One inverted residual block, channels already scaled by the width multiplier.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlockSpec {
    /// Input channels.
    pub input: usize,
    /// Depthwise kernel size.
    pub kernel: usize,
    /// Expanded channels (the depthwise convolution's width).
    pub expanded: usize,
    /// Output channels.
    pub output: usize,
    /// Squeeze-and-excitation after the depthwise convolution.
    pub se: bool,
    /// Hard-swish (`true`) or ReLU activations.
    pub hard_swish: bool,
    /// Stride of the depthwise convolution.
    pub stride: usize,
}

impl BlockSpec {
    /// The block adds its input to its output.
    pub fn residual(&self) -> bool {
        self.stride == 1 && self.input == self.output
    }

    /// The squeeze width of its squeeze-and-excitation.
    pub fn squeeze(&self) -> usize {
        make_divisible((self.expanded / 4) as f64, 8)
    }
}

/// The channels of the whole network.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Output channels of the first convolution (`features.0`).
    pub stem: usize,
    /// The inverted residual blocks (`features.1` ...).
    pub blocks: Vec<BlockSpec>,
    /// Output channels of the last convolution (`features.{n+1}`): the pooled features.
    pub last_conv: usize,
    /// Width of the classifier's hidden layer (`classifier.0`).
    pub last_channel: usize,
}

/// torchvision's `_make_divisible(v, divisor)`: round to a multiple of `divisor`, never
/// below `divisor` and never more than 10 % below `v`.
pub fn make_divisible(v: f64, divisor: usize) -> usize {
    let d = divisor as f64;
    let mut new_v = (((v + d / 2.0) as usize) / divisor * divisor).max(divisor);
    if (new_v as f64) < 0.9 * v {
        new_v += divisor;
    }
    new_v
}

impl Layout {
    /// The layout of `arch` at width multiplier `width`.
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] for a width that is not finite and positive, or so
    /// large that channels overflow (above 16).
    ///
    /// # Examples
    /// ```
    /// use vern_classify::{Arch, Layout};
    /// let l = Layout::new(Arch::Small, 1.0)?;
    /// assert_eq!((l.stem, l.blocks.len(), l.last_conv, l.last_channel), (16, 11, 576, 1024));
    /// let l = Layout::new(Arch::Large, 0.5)?;
    /// assert_eq!((l.blocks.len(), l.last_conv), (15, 480));
    /// # Ok::<(), vern_classify::ClassifyError>(())
    /// ```
    pub fn new(arch: Arch, width: f64) -> Result<Self> {
        crate::error::positive("width", width)?;
        if width > 16.0 {
            return Err(ClassifyError::from(vern_core::ConfigViolation::new(
                "width",
                width,
                "must be at most 16",
            )));
        }
        let adj = |c: usize| make_divisible(c as f64 * width, 8);
        // (input, kernel, expanded, output, se, hard-swish, stride), torchvision's tables.
        let table: &[(usize, usize, usize, usize, bool, bool, usize)] = match arch {
            Arch::Large => &[
                (16, 3, 16, 16, false, false, 1),
                (16, 3, 64, 24, false, false, 2),
                (24, 3, 72, 24, false, false, 1),
                (24, 5, 72, 40, true, false, 2),
                (40, 5, 120, 40, true, false, 1),
                (40, 5, 120, 40, true, false, 1),
                (40, 3, 240, 80, false, true, 2),
                (80, 3, 200, 80, false, true, 1),
                (80, 3, 184, 80, false, true, 1),
                (80, 3, 184, 80, false, true, 1),
                (80, 3, 480, 112, true, true, 1),
                (112, 3, 672, 112, true, true, 1),
                (112, 5, 672, 160, true, true, 2),
                (160, 5, 960, 160, true, true, 1),
                (160, 5, 960, 160, true, true, 1),
            ],
            Arch::Small => &[
                (16, 3, 16, 16, true, false, 2),
                (16, 3, 72, 24, false, false, 2),
                (24, 3, 88, 24, false, false, 1),
                (24, 5, 96, 40, true, true, 2),
                (40, 5, 240, 40, true, true, 1),
                (40, 5, 240, 40, true, true, 1),
                (40, 5, 120, 48, true, true, 1),
                (48, 5, 144, 48, true, true, 1),
                (48, 5, 288, 96, true, true, 2),
                (96, 5, 576, 96, true, true, 1),
                (96, 5, 576, 96, true, true, 1),
            ],
        };
        let blocks: Vec<BlockSpec> = table
            .iter()
            .map(|&(i, k, e, o, se, hs, s)| BlockSpec {
                input: adj(i),
                kernel: k,
                expanded: adj(e),
                output: adj(o),
                se,
                hard_swish: hs,
                stride: s,
            })
            .collect();
        let last_in = blocks.last().map_or(16, |b| b.output);
        Ok(Self {
            stem: blocks[0].input,
            last_conv: 6 * last_in,
            last_channel: adj(match arch {
                Arch::Large => 1280,
                Arch::Small => 1024,
            }),
            blocks,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn make_divisible_matches_torchvision() {
        // Values torchvision gives (_make_divisible in torchvision.models._utils).
        assert_eq!(make_divisible(16.0 * 0.5, 8), 8);
        assert_eq!(make_divisible(72.0 * 0.5, 8), 40);
        assert_eq!(make_divisible(88.0 * 0.5, 8), 48);
        assert_eq!(make_divisible(96.0 * 0.75, 8), 72);
        assert_eq!(make_divisible(18.0, 8), 24);
        assert_eq!(make_divisible(3.0, 8), 8);
    }

    #[test]
    fn small_half_width() {
        let l = Layout::new(Arch::Small, 0.5).unwrap();
        assert_eq!(l.stem, 8);
        assert_eq!(l.blocks[0].squeeze(), 8);
        assert_eq!(l.blocks.last().unwrap().output, 48);
        assert_eq!(l.last_conv, 288);
        assert_eq!(l.last_channel, 512);
    }
}
