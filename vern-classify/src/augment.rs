//! Seeded augmentations for few-shot photo sets: a flip, a random crop at a random scale and
//! aspect, a small rotation, and brightness, contrast and saturation jitter, applied to
//! preprocessed (normalised, channel-major) images.

use crate::data::{IMAGENET_MEAN, IMAGENET_STD};
use crate::error::{ClassifyError, Result};
use crate::rng::Rng;

/// What the training batches are augmented with.
///
/// Hue is left alone: the colour of grass (green, straw) is part of what a class looks like.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augment {
    /// Flip left to right half the time (default true).
    pub flip: bool,
    /// The smallest share of the image's area a crop keeps (default 0.6; 1 is no crop).
    pub min_crop_area: f64,
    /// The largest rotation either way, degrees (default 10).
    pub max_rotation_deg: f64,
    /// Brightness, contrast and saturation are each scaled by a factor drawn from
    /// `[1 - jitter, 1 + jitter]` (default 0.25; 0 is none).
    pub jitter: f64,
}

impl Default for Augment {
    fn default() -> Self {
        Self {
            flip: true,
            min_crop_area: 0.6,
            max_rotation_deg: 10.0,
            jitter: 0.25,
        }
    }
}

impl Augment {
    /// No augmentation at all.
    pub const NONE: Self = Self {
        flip: false,
        min_crop_area: 1.0,
        max_rotation_deg: 0.0,
        jitter: 0.0,
    };

    /// Flips only, as training did before the other augmentations existed.
    pub const FLIP_ONLY: Self = Self {
        flip: true,
        ..Self::NONE
    };

    /// Checks the ranges.
    ///
    /// # Errors
    /// [`ClassifyError::InvalidConfig`] naming the field: `min_crop_area` outside `(0, 1]`,
    /// `max_rotation_deg` outside `[0, 45]`, `jitter` outside `[0, 1)`.
    pub fn validate(&self) -> Result<()> {
        let check = |field, v: f64, ok: bool, reason| {
            if ok {
                Ok(())
            } else {
                Err(ClassifyError::from(vern_core::ConfigViolation::new(
                    field, v, reason,
                )))
            }
        };
        let (a, r, j) = (self.min_crop_area, self.max_rotation_deg, self.jitter);
        check(
            "min_crop_area",
            a,
            a > 0.0 && a <= 1.0,
            "must lie in (0, 1]",
        )?;
        check(
            "max_rotation_deg",
            r,
            (0.0..=45.0).contains(&r),
            "must lie in [0, 45]",
        )?;
        check("jitter", j, (0.0..1.0).contains(&j), "must lie in [0, 1)")
    }

    /// `true` when it changes nothing.
    pub fn is_none(&self) -> bool {
        !self.flip
            && self.min_crop_area >= 1.0
            && self.max_rotation_deg == 0.0
            && self.jitter == 0.0
    }

    /// Writes an augmented copy of the preprocessed `size x size` image `src` into `dst`
    /// (both `3 * size * size` floats, channel-major, ImageNet-normalised), drawing from
    /// `rng`.
    pub(crate) fn apply(&self, src: &[f32], dst: &mut [f32], size: usize, rng: &mut Rng) {
        let plane = size * size;
        let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        let flip = self.flip && uniform(0.0, 1.0) < 0.5;
        // Crop side lengths (shares of the image) from its area and aspect ratio.
        let area = uniform(self.min_crop_area.min(1.0), 1.0);
        // The aspect ratio varies only where there is room to crop.
        let aspect = if self.min_crop_area < 1.0 {
            uniform((0.75f64).ln(), (4.0f64 / 3.0).ln()).exp()
        } else {
            1.0
        };
        let (sw, sh) = (
            (area * aspect).sqrt().min(1.0),
            (area / aspect).sqrt().min(1.0),
        );
        let (cx, cy) = (
            uniform(-(1.0 - sw) / 2.0, (1.0 - sw) / 2.0),
            uniform(-(1.0 - sh) / 2.0, (1.0 - sh) / 2.0),
        );
        let theta = uniform(-self.max_rotation_deg, self.max_rotation_deg).to_radians();
        let (sin, cos) = theta.sin_cos();
        let j = self.jitter;
        let (bright, contrast, sat) = (
            uniform(1.0 - j, 1.0 + j) as f32,
            uniform(1.0 - j, 1.0 + j) as f32,
            uniform(1.0 - j, 1.0 + j) as f32,
        );
        let n = size as f64;
        // Bilinear sample of channel c at source pixel coordinates (x, y), edges clamped.
        let sample = |c: usize, x: f64, y: f64| {
            let (x, y) = (x.clamp(0.0, n - 1.0), y.clamp(0.0, n - 1.0));
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(size - 1), (y0 + 1).min(size - 1));
            let (tx, ty) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
            let p = &src[c * plane..(c + 1) * plane];
            let top = p[y0 * size + x0] * (1.0 - tx) + p[y0 * size + x1] * tx;
            let bot = p[y1 * size + x0] * (1.0 - tx) + p[y1 * size + x1] * tx;
            top * (1.0 - ty) + bot * ty
        };
        // Geometry, back in [0, 1] colour values, with brightness applied.
        let mut rgb = vec![0f32; 3 * plane];
        for oy in 0..size {
            for ox in 0..size {
                let u = (ox as f64 + 0.5) / n - 0.5;
                let v = (oy as f64 + 0.5) / n - 0.5;
                let u = if flip { -u } else { u };
                let (ru, rv) = (cos * u * sw - sin * v * sh, sin * u * sw + cos * v * sh);
                let (x, y) = ((cx + ru + 0.5) * n - 0.5, (cy + rv + 0.5) * n - 0.5);
                for c in 0..3 {
                    let val = sample(c, x, y) * IMAGENET_STD[c] + IMAGENET_MEAN[c];
                    rgb[c * plane + oy * size + ox] = val * bright;
                }
            }
        }
        // Contrast about the mean grey, saturation about each pixel's grey (ITU-R 601).
        let grey = |rgb: &[f32], i: usize| {
            0.299 * rgb[i] + 0.587 * rgb[plane + i] + 0.114 * rgb[2 * plane + i]
        };
        let mean_grey = (0..plane).map(|i| grey(&rgb, i)).sum::<f32>() / plane.max(1) as f32;
        for i in 0..plane {
            let g = grey(&rgb, i);
            for c in 0..3 {
                let x = rgb[c * plane + i];
                let x = (x - mean_grey) * contrast + mean_grey;
                let g = (g - mean_grey) * contrast + mean_grey;
                let x = (g + (x - g) * sat).clamp(0.0, 1.0);
                dst[c * plane + i] = (x - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(size: usize) -> Vec<f32> {
        (0..3 * size * size)
            .map(|i| {
                let c = i / (size * size);
                let v = ((i * 37) % 255) as f32 / 255.0;
                (v - IMAGENET_MEAN[c]) / IMAGENET_STD[c]
            })
            .collect()
    }

    #[test]
    fn none_is_the_identity_and_a_flip_mirrors() {
        let s = 12;
        let src = image(s);
        let mut dst = vec![0f32; src.len()];
        Augment::NONE.apply(&src, &mut dst, s, &mut Rng::new(1));
        for (a, b) in src.iter().zip(&dst) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        // Flip-only flips about half the draws, each an exact mirror.
        let mut flipped = 0;
        let mut rng = Rng::new(2);
        for _ in 0..40 {
            Augment::FLIP_ONLY.apply(&src, &mut dst, s, &mut rng);
            let mirror = (0..3 * s).all(|row| {
                (0..s).all(|x| (dst[row * s + x] - src[row * s + s - 1 - x]).abs() < 1e-4)
            });
            let same = src.iter().zip(&dst).all(|(a, b)| (a - b).abs() < 1e-4);
            assert!(mirror || same);
            flipped += mirror as usize;
        }
        assert!((10..=30).contains(&flipped), "{flipped} of 40");
    }

    #[test]
    fn the_default_changes_the_image_within_colour_range_and_is_seeded() {
        let s = 16;
        let src = image(s);
        let (mut a, mut b) = (vec![0f32; src.len()], vec![0f32; src.len()]);
        Augment::default().apply(&src, &mut a, s, &mut Rng::new(7));
        Augment::default().apply(&src, &mut b, s, &mut Rng::new(7));
        assert_eq!(a, b);
        assert!(src.iter().zip(&a).any(|(x, y)| (x - y).abs() > 0.05));
        for (i, v) in a.iter().enumerate() {
            let c = i / (s * s);
            let raw = v * IMAGENET_STD[c] + IMAGENET_MEAN[c];
            assert!((-1e-4..=1.0 + 1e-4).contains(&raw), "{raw}");
        }
        assert!(Augment::default().validate().is_ok());
        for bad in [
            Augment {
                min_crop_area: 0.0,
                ..Augment::default()
            },
            Augment {
                max_rotation_deg: 90.0,
                ..Augment::default()
            },
            Augment {
                jitter: 1.0,
                ..Augment::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
