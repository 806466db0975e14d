//! Parity of `preprocess_into`'s antialiased resize with Pillow's bilinear resize, which is
//! torchvision's `Resize(antialias=True)` on a PIL image, from the fixtures
//! `tools/resize_fixture.py` writes; and how far from them two-tap sampling lands.

use std::path::PathBuf;

use vern_classify::{IMAGENET_MEAN, IMAGENET_STD, preprocess_into};
use vern_core::{PixelRect, RgbImageView};

/// The fixture script's test pattern, `w x h` RGB.
fn pattern(w: u32, h: u32) -> Vec<u8> {
    let mut px = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h as u64 {
        for x in 0..w as u64 {
            px.push((((37 * x) ^ (91 * y)) & 255) as u8);
            px.push((((x * y) >> 3) & 255) as u8);
            px.push(if (x / 2 + y / 3) % 2 == 1 { 255 } else { 0 });
        }
    }
    px
}

/// `preprocess_into`'s output back on the 0..255 scale, pixel-major as the fixture.
fn resized(px: &[u8], (w, h): (u32, u32), rect: PixelRect, size: usize) -> Vec<f32> {
    let view = RgbImageView::new(w, h, px).unwrap();
    let mut out = vec![0f32; 3 * size * size];
    preprocess_into(view, rect, size, &mut out).unwrap();
    let plane = size * size;
    (0..plane)
        .flat_map(|i| (0..3).map(move |c| (c, i)))
        .map(|(c, i)| (out[c * plane + i] * IMAGENET_STD[c] + IMAGENET_MEAN[c]) * 255.0)
        .collect()
}

fn fixture(name: &str) -> Vec<f32> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/resize")
        .join(name);
    let img = image::open(&path).unwrap().to_rgb8();
    img.into_raw().into_iter().map(f32::from).collect()
}

/// The largest and the mean absolute difference, in levels of 255.
fn diff(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len());
    let d: Vec<f32> = a.iter().zip(b).map(|(a, b)| (a - b).abs()).collect();
    let max = d.iter().copied().fold(0.0, f32::max);
    (max, d.iter().sum::<f32>() / d.len() as f32)
}

/// Two-tap bilinear of the same rectangle, as the resize was before it filtered.
fn two_tap(px: &[u8], (w, _): (u32, u32), rect: PixelRect, size: usize) -> Vec<f32> {
    let (rw, rh) = (rect.width() as f32, rect.height() as f32);
    let at = |x: usize, y: usize, c: usize| {
        px[((rect.v0 as usize + y) * w as usize + rect.u0 as usize + x) * 3 + c] as f32
    };
    let mut out = Vec::with_capacity(3 * size * size);
    for oy in 0..size {
        for ox in 0..size {
            let fx = ((ox as f32 + 0.5) * rw / size as f32 - 0.5).clamp(0.0, rw - 1.0);
            let fy = ((oy as f32 + 0.5) * rh / size as f32 - 0.5).clamp(0.0, rh - 1.0);
            let (x0, y0) = (fx as usize, fy as usize);
            let (x1, y1) = ((x0 + 1).min(rw as usize - 1), (y0 + 1).min(rh as usize - 1));
            let (tx, ty) = (fx - x0 as f32, fy - y0 as f32);
            for c in 0..3 {
                let top = at(x0, y0, c) * (1.0 - tx) + at(x1, y0, c) * tx;
                let bot = at(x0, y1, c) * (1.0 - tx) + at(x1, y1, c) * tx;
                out.push(top * (1.0 - ty) + bot * ty);
            }
        }
    }
    out
}

#[test]
fn a_large_shrink_matches_pillows_antialiased_bilinear_and_two_taps_do_not() {
    let small = pattern(400, 300);
    let photo = pattern(4000, 3000);
    let rect = |u0, v0, u1, v1| PixelRect { u0, v0, u1, v1 };
    let cases = [
        (
            "full_400x300_to_64.png",
            &small,
            (400, 300),
            rect(0, 0, 400, 300),
            64,
        ),
        (
            "crop_400x300_to_64.png",
            &small,
            (400, 300),
            rect(37, 21, 389, 280),
            64,
        ),
        (
            "photo_quadrant_to_224.png",
            &photo,
            (4000, 3000),
            rect(0, 0, 2000, 1500),
            224,
        ),
    ];
    for (name, px, dims, r, size) in cases {
        let want = fixture(name);
        let (max, mean) = diff(&resized(px, dims, r, size), &want);
        // Pillow rounds to whole levels after each of its two passes, in fixed point: at
        // most a level apart, and about a quarter on average.
        assert!(max <= 1.0 && mean <= 0.4, "{name}: max {max}, mean {mean}");
        let (_, aliased) = diff(&two_tap(px, dims, r, size), &want);
        assert!(
            aliased > 20.0 * mean.max(0.1),
            "{name}: two taps only {aliased} off"
        );
    }
}
