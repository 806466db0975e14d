//! Datasets in a folder per class, and the preprocessing every image goes through: resized
//! (bilinear) to a square input and normalised with ImageNet's mean and deviation, as
//! torchvision's pretrained MobileNetV3 expects.

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use vern_core::{PixelRect, RgbImageView, VegetationClass};

use crate::augment::Augment;
use crate::error::{ClassifyError, Result};
use crate::rng::Rng;

/// ImageNet's per-channel mean (RGB).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet's per-channel standard deviation (RGB).
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// Resizes the rectangle `rect` of `image` to `size x size` and writes it normalised,
/// channel-major, into `out` (`3 * size * size` floats).
///
/// Along an axis shrunk by at most 2x (or grown), the resize is bilinear with PyTorch's
/// half-pixel centres (`align_corners=False`). Along an axis shrunk by more, two taps would
/// skip most source pixels and grass texture would alias, so the triangle filter is widened
/// by the shrink factor, as torchvision's `Resize(antialias=True)` and Pillow's bilinear
/// resize do: every source pixel under an output pixel counts.
///
/// # Errors
/// [`ClassifyError::Input`] when `rect` is empty or reaches outside the image, `size` is 0,
/// or `out` is shorter than `3 * size * size`.
pub fn preprocess_into(
    image: RgbImageView<'_>,
    rect: PixelRect,
    size: usize,
    out: &mut [f32],
) -> Result<()> {
    if rect.width() == 0
        || rect.height() == 0
        || rect.u1 > image.width()
        || rect.v1 > image.height()
        || size == 0
        || out.len() < 3 * size * size
    {
        return Err(ClassifyError::Input(format!(
            "cannot resize {rect:?} of a {}x{} image to {size}x{size} into {} floats",
            image.width(),
            image.height(),
            out.len()
        )));
    }
    let (rw, rh) = (rect.width() as usize, rect.height() as usize);
    if rw > 2 * size || rh > 2 * size {
        resize_filtered(image, rect, size, out);
        return Ok(());
    }
    let (w, h) = (rect.width().max(1) as f32, rect.height().max(1) as f32);
    let data = image.data();
    let stride = image.width() as usize * 3;
    // The two source columns (as byte offsets) and the weight of the second, per output column.
    let taps = |len: f32, scale: f32, o: usize| {
        let f = ((o as f32 + 0.5) * scale - 0.5).clamp(0.0, len - 1.0);
        let a = f.floor() as usize;
        (a, (a + 1).min(len as usize - 1), f - a as f32)
    };
    let (sx, sy) = (w / size as f32, h / size as f32);
    let cols: Vec<(usize, usize, f32)> = (0..size)
        .map(|ox| {
            let (a, b, t) = taps(w, sx, ox);
            ((rect.u0 as usize + a) * 3, (rect.u0 as usize + b) * 3, t)
        })
        .collect();
    let plane = size * size;
    let norm: [(f32, f32); 3] = core::array::from_fn(|c| {
        (
            1.0 / (255.0 * IMAGENET_STD[c]),
            IMAGENET_MEAN[c] / IMAGENET_STD[c],
        )
    });
    // Separable: each source row a tile needs is resampled across once, into channel-major
    // floats (most rows serve two output rows), then each output row blends two of them in
    // contiguous, vectorisable runs.
    let across = |y: usize, dst: &mut [f32]| {
        let r = &data[(rect.v0 as usize + y) * stride..];
        for (ox, &(a, b, tx)) in cols.iter().enumerate() {
            for c in 0..3 {
                let (l, rr) = (r[a + c] as f32, r[b + c] as f32);
                dst[c * size + ox] = l * (1.0 - tx) + rr * tx;
            }
        }
    };
    // The two rows last resampled, and which source rows they are.
    let (mut top, mut bot) = (vec![0f32; 3 * size], vec![0f32; 3 * size]);
    let (mut top_y, mut bot_y) = (usize::MAX, usize::MAX);
    for oy in 0..size {
        let (y0, y1, ty) = taps(h, sy, oy);
        if top_y != y0 {
            if bot_y == y0 {
                std::mem::swap(&mut top, &mut bot);
                std::mem::swap(&mut top_y, &mut bot_y);
            } else {
                across(y0, &mut top);
                top_y = y0;
            }
        }
        if bot_y != y1 {
            across(y1, &mut bot);
            bot_y = y1;
        }
        for (c, &(k, m)) in norm.iter().enumerate() {
            let o = &mut out[c * plane + oy * size..c * plane + (oy + 1) * size];
            let (t, b) = (
                &top[c * size..(c + 1) * size],
                &bot[c * size..(c + 1) * size],
            );
            for ((o, t), b) in o.iter_mut().zip(t).zip(b) {
                *o = (t * (1.0 - ty) + b * ty) * k - m;
            }
        }
    }
    Ok(())
}

/// The source taps of every output index along an axis of `len` source pixels resized to
/// `size`: the first source index and the weights from it on, summing to 1. Shrunk by more
/// than 2x, the triangle filter widened by the shrink factor (support `len / size` on each
/// side, Pillow's coefficients); otherwise the two taps of half-pixel bilinear.
fn axis_taps(len: usize, size: usize) -> Vec<(usize, Vec<f32>)> {
    let scale = len as f64 / size as f64;
    (0..size)
        .map(|o| {
            let centre = (o as f64 + 0.5) * scale;
            if len > 2 * size {
                let lo = ((centre - scale + 0.5) as usize).min(len - 1);
                let hi = ((centre + scale + 0.5) as usize).clamp(lo + 1, len);
                let w: Vec<f64> = (lo..hi)
                    .map(|j| (1.0 - ((j as f64 - centre + 0.5) / scale).abs()).max(0.0))
                    .collect();
                let sum: f64 = w.iter().sum();
                let w = if sum > 0.0 {
                    w.iter().map(|x| (x / sum) as f32).collect()
                } else {
                    vec![1.0 / w.len() as f32; w.len()]
                };
                (lo, w)
            } else {
                let f = (centre - 0.5).clamp(0.0, (len - 1) as f64);
                let a = f.floor() as usize;
                let t = (f - a as f64) as f32;
                if a + 1 < len {
                    (a, vec![1.0 - t, t])
                } else {
                    (a, vec![1.0])
                }
            }
        })
        .collect()
}

/// [`preprocess_into`]'s resize through [`axis_taps`] on both axes, for a rectangle shrunk by
/// more than 2x along one of them; `rect`, `size` and `out` are already checked.
fn resize_filtered(image: RgbImageView<'_>, rect: PixelRect, size: usize, out: &mut [f32]) {
    let (rw, rh) = (rect.width() as usize, rect.height() as usize);
    let (cols, rows) = (axis_taps(rw, size), axis_taps(rh, size));
    let data = image.data();
    let stride = image.width() as usize * 3;
    // Across first, every source row of the rectangle into channel-major floats.
    let mut across = vec![0f32; rh * 3 * size];
    for (y, dst) in across.chunks_exact_mut(3 * size).enumerate() {
        let row = &data[(rect.v0 as usize + y) * stride + rect.u0 as usize * 3..];
        for (ox, (first, w)) in cols.iter().enumerate() {
            let mut acc = [0f32; 3];
            for (k, &wk) in w.iter().enumerate() {
                let p = &row[(first + k) * 3..(first + k) * 3 + 3];
                for c in 0..3 {
                    acc[c] += wk * p[c] as f32;
                }
            }
            for c in 0..3 {
                dst[c * size + ox] = acc[c];
            }
        }
    }
    // Then down, each output row a weighted sum of source rows, and normalised.
    let plane = size * size;
    for (oy, (first, w)) in rows.iter().enumerate() {
        for c in 0..3 {
            let (k, m) = (
                1.0 / (255.0 * IMAGENET_STD[c]),
                IMAGENET_MEAN[c] / IMAGENET_STD[c],
            );
            let o = &mut out[c * plane + oy * size..c * plane + (oy + 1) * size];
            o.fill(0.0);
            for (j, &wj) in w.iter().enumerate() {
                let src = &across[(first + j) * 3 * size + c * size..][..size];
                for (o, s) in o.iter_mut().zip(src) {
                    *o += wj * s;
                }
            }
            for o in o.iter_mut() {
                *o = *o * k - m;
            }
        }
    }
}

/// An image file and its class.
pub type LabelledFile = (VegetationClass, PathBuf);

/// The file extensions a dataset's images may have (any case): PNG, JPEG (what cameras and
/// phones write), WebP and BMP.
pub const IMAGE_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "webp", "bmp"];

/// A dataset on disk: `root/sparse_grass/*.png`, `root/dense_grass`, `root/bush`,
/// `root/tree` (any of [`IMAGE_EXTENSIONS`]), files sorted by name.
#[derive(Clone, Debug, PartialEq)]
pub struct FolderDataset {
    root: PathBuf,
    files: Vec<(VegetationClass, PathBuf)>,
}

impl FolderDataset {
    /// Lists the images under `root`.
    ///
    /// # Errors
    /// [`ClassifyError::Dataset`] when a class folder is missing or holds no image.
    pub fn open(root: impl AsRef<Path>) -> Result<Self> {
        Self::list(root.as_ref(), true)
    }

    /// Lists the images under `root`, where a class folder may be missing or empty (images
    /// to add to a classifier's references, for some classes only).
    ///
    /// # Errors
    /// [`ClassifyError::Dataset`] when no class folder holds an image, or one that is there
    /// cannot be read.
    pub fn open_some(root: impl AsRef<Path>) -> Result<Self> {
        let set = Self::list(root.as_ref(), false)?;
        if set.files.is_empty() {
            return Err(ClassifyError::Dataset {
                root: set.root,
                reason: "no class folder holds a PNG, JPEG, WebP or BMP image".into(),
            });
        }
        Ok(set)
    }

    fn list(root: &Path, every_class: bool) -> Result<Self> {
        let root = root.to_owned();
        let mut files = Vec::new();
        for class in VegetationClass::ALL {
            let dir = root.join(class.name());
            if !every_class && !dir.exists() {
                continue;
            }
            let entries = std::fs::read_dir(&dir).map_err(|e| ClassifyError::Dataset {
                root: root.clone(),
                reason: format!("class folder {}: {e}", dir.display()),
            })?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                        IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str())
                    })
                })
                .collect();
            if found.is_empty() && every_class {
                return Err(ClassifyError::Dataset {
                    root: root.clone(),
                    reason: format!(
                        "class folder {} holds no PNG, JPEG, WebP or BMP image",
                        dir.display()
                    ),
                });
            }
            found.sort();
            files.extend(found.into_iter().map(|p| (class, p)));
        }
        Ok(Self { root, files })
    }

    /// The root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Every image, with its class.
    pub fn files(&self) -> &[(VegetationClass, PathBuf)] {
        &self.files
    }

    /// Splits the files into training and validation, `val_fraction` of each class to
    /// validation (at least one image of each class stays for training), shuffled by
    /// `seed`.
    pub fn split(&self, val_fraction: f64, seed: u64) -> (Vec<LabelledFile>, Vec<LabelledFile>) {
        let mut rng = Rng::new(seed);
        let (mut train, mut val) = (Vec::new(), Vec::new());
        for class in VegetationClass::ALL {
            let mut of: Vec<_> = self
                .files
                .iter()
                .filter(|(c, _)| *c == class)
                .cloned()
                .collect();
            rng.shuffle(&mut of);
            let n_val = ((of.len() as f64 * val_fraction.clamp(0.0, 1.0)).round() as usize)
                .min(of.len() - 1);
            val.extend(of.drain(..n_val));
            train.extend(of);
        }
        (train, val)
    }
}

/// Images decoded and preprocessed into memory.
#[derive(Clone, Debug)]
pub struct ImageSet {
    /// Input size, px.
    pub size: usize,
    /// `3 * size * size` floats an image, back to back.
    pub pixels: Vec<f32>,
    /// Each image's class.
    pub labels: Vec<VegetationClass>,
    /// Each image's file.
    pub files: Vec<PathBuf>,
    /// Files that could not be read or decoded, skipped.
    pub skipped: Vec<(PathBuf, String)>,
}

impl ImageSet {
    /// Decodes and preprocesses `files`; unreadable ones are skipped and listed in
    /// [`ImageSet::skipped`].
    pub fn load(files: &[(VegetationClass, PathBuf)], size: usize) -> Self {
        let per = 3 * size * size;
        let mut set = Self {
            size,
            pixels: Vec::with_capacity(files.len() * per),
            labels: Vec::with_capacity(files.len()),
            files: Vec::with_capacity(files.len()),
            skipped: Vec::new(),
        };
        for (class, path) in files {
            match image::open(path) {
                Ok(img) => {
                    let rgb = img.to_rgb8();
                    let (w, h) = rgb.dimensions();
                    let Ok(view) = RgbImageView::new(w, h, rgb.as_raw()) else {
                        set.skipped.push((path.clone(), "empty image".into()));
                        continue;
                    };
                    let start = set.pixels.len();
                    set.pixels.resize(start + per, 0.0);
                    let rect = PixelRect {
                        u0: 0,
                        v0: 0,
                        u1: w,
                        v1: h,
                    };
                    match preprocess_into(view, rect, size, &mut set.pixels[start..]) {
                        Ok(()) => {
                            set.labels.push(*class);
                            set.files.push(path.clone());
                        }
                        Err(e) => {
                            set.pixels.truncate(start);
                            set.skipped.push((path.clone(), e.to_string()));
                        }
                    }
                }
                Err(e) => set.skipped.push((path.clone(), e.to_string())),
            }
        }
        set
    }

    /// Number of images.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// The file name of image `i` (empty when the set has no file for it): what a
    /// reference is saved with, so that a user can see which photos stand for a class.
    pub fn file_name(&self, i: usize) -> String {
        self.files
            .get(i)
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// `true` when no image loaded.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The indices of the images of each class.
    pub fn by_class(&self) -> [Vec<usize>; VegetationClass::COUNT] {
        let mut out: [Vec<usize>; 4] = Default::default();
        for (i, c) in self.labels.iter().enumerate() {
            out[c.index()].push(i);
        }
        out
    }

    /// A batch `[n, 3, S, S]` of the images `idx`, each flipped left to right where `flip`
    /// says so.
    ///
    /// # Errors
    /// [`ClassifyError::Input`] for an index past the set's end.
    pub fn batch(&self, idx: &[usize], flip: &[bool], device: &Device) -> Result<Tensor> {
        let s = self.size;
        let per = 3 * s * s;
        let mut data = Vec::with_capacity(idx.len() * per);
        for (k, &i) in idx.iter().enumerate() {
            let img = self.pixels.get(i * per..(i + 1) * per).ok_or_else(|| {
                ClassifyError::Input(format!("image {i} of a set of {}", self.len()))
            })?;
            if flip.get(k).copied().unwrap_or(false) {
                for row in img.chunks_exact(s) {
                    data.extend(row.iter().rev());
                }
            } else {
                data.extend_from_slice(img);
            }
        }
        Ok(Tensor::from_vec(data, (idx.len(), 3, s, s), device)?)
    }

    /// A batch `[n, 3, S, S]` of the images `idx`, each augmented by `augment` with draws
    /// from `rng`.
    ///
    /// # Errors
    /// [`ClassifyError::Input`] for an index past the set's end.
    pub(crate) fn augmented_batch(
        &self,
        idx: &[usize],
        augment: &Augment,
        rng: &mut Rng,
        device: &Device,
    ) -> Result<Tensor> {
        let s = self.size;
        let per = 3 * s * s;
        let mut data = vec![0f32; idx.len() * per];
        for (&i, out) in idx.iter().zip(data.chunks_exact_mut(per)) {
            let img = self.pixels.get(i * per..(i + 1) * per).ok_or_else(|| {
                ClassifyError::Input(format!("image {i} of a set of {}", self.len()))
            })?;
            augment.apply(img, out, s, rng);
        }
        Ok(Tensor::from_vec(data, (idx.len(), 3, s, s), device)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the formula written out pixel by pixel: bilinear with PyTorch's half-pixel
    /// centres, then `(v / 255 - mean) / std`.
    #[test]
    fn preprocess_matches_the_formula() {
        let (iw, ih) = (37u32, 23u32);
        let px: Vec<u8> = (0..iw * ih * 3).map(|i| (i * 53 % 256) as u8).collect();
        let view = RgbImageView::new(iw, ih, &px).unwrap();
        let rect = PixelRect {
            u0: 3,
            v0: 2,
            u1: 30,
            v1: 21,
        };
        // Down (27 x 19 to 16) and up (to 40, where source rows repeat).
        for size in [16, 40] {
            check_resize(&px, view, rect, size);
        }
    }

    #[test]
    fn the_filtered_path_is_the_bilinear_one_where_no_axis_shrinks_by_more_than_2x() {
        let (iw, ih) = (61u32, 47u32);
        let px: Vec<u8> = (0..iw * ih * 3).map(|i| (i * 97 % 251) as u8).collect();
        let view = RgbImageView::new(iw, ih, &px).unwrap();
        let rect = PixelRect {
            u0: 5,
            v0: 3,
            u1: 57,
            v1: 44,
        };
        for size in [26, 32, 64] {
            let mut fast = vec![0f32; 3 * size * size];
            let mut filtered = vec![0f32; 3 * size * size];
            preprocess_into(view, rect, size, &mut fast).unwrap();
            resize_filtered(view, rect, size, &mut filtered);
            for (a, b) in fast.iter().zip(&filtered) {
                assert!((a - b).abs() < 1e-4, "size {size}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn a_wide_filter_weighs_every_source_pixel_and_sums_to_one() {
        for (len, size) in [(2000, 224), (400, 64), (129, 64), (7, 1)] {
            let taps = axis_taps(len, size);
            let mut covered = vec![false; len];
            for (first, w) in &taps {
                assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5);
                assert!(first + w.len() <= len);
                for (k, &wk) in w.iter().enumerate() {
                    covered[first + k] |= wk > 0.0;
                }
            }
            assert!(covered.iter().all(|&c| c), "{len} -> {size}");
        }
        // At 2x and less, the two bilinear taps.
        assert!(axis_taps(128, 64).iter().all(|(_, w)| w.len() <= 2));
    }

    fn check_resize(px: &[u8], view: RgbImageView<'_>, rect: PixelRect, size: usize) {
        let iw = view.width();
        let mut got = vec![0f32; 3 * size * size];
        preprocess_into(view, rect, size, &mut got).unwrap();
        // Outside the image, or into too small a buffer: errors.
        let outside = PixelRect {
            u0: 30,
            v0: 0,
            u1: 40,
            v1: 10,
        };
        assert!(preprocess_into(view, outside, size, &mut got).is_err());
        assert!(preprocess_into(view, rect, size, &mut got[..10]).is_err());
        let (w, h) = (rect.width() as f32, rect.height() as f32);
        let at = |x: usize, y: usize, c: usize| {
            px[((rect.v0 as usize + y) * iw as usize + rect.u0 as usize + x) * 3 + c] as f32
        };
        for oy in 0..size {
            for ox in 0..size {
                let fx = ((ox as f32 + 0.5) * w / size as f32 - 0.5).clamp(0.0, w - 1.0);
                let fy = ((oy as f32 + 0.5) * h / size as f32 - 0.5).clamp(0.0, h - 1.0);
                let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
                let (x1, y1) = ((x0 + 1).min(w as usize - 1), (y0 + 1).min(h as usize - 1));
                let (tx, ty) = (fx - x0 as f32, fy - y0 as f32);
                for c in 0..3 {
                    let v = (at(x0, y0, c) * (1.0 - tx) + at(x1, y0, c) * tx) * (1.0 - ty)
                        + (at(x0, y1, c) * (1.0 - tx) + at(x1, y1, c) * tx) * ty;
                    let want = (v / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
                    let g = got[c * size * size + oy * size + ox];
                    assert!((g - want).abs() < 1e-4, "({ox}, {oy}, {c}): {g} vs {want}");
                }
            }
        }
    }
}
