//! Pictures of a world from above, with trajectories.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::error::{Result, SimError};
use crate::world::{GrassDensity, Object, World};

/// A path to draw over a world: world-frame points, a colour and where it ended badly.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// The points, m.
    pub points: Vec<[f64; 2]>,
    /// RGB colour.
    pub color: [u8; 3],
    /// Where it collided, if it did (drawn as a cross).
    pub collision: Option<[f64; 2]>,
    /// Draw the points as dots (a lidar scan, say) instead of a line.
    pub dots: bool,
}

impl Track {
    /// A line through `points` in `color`.
    pub fn line(points: Vec<[f64; 2]>, color: [u8; 3]) -> Self {
        Self {
            points,
            color,
            collision: None,
            dots: false,
        }
    }

    /// Dots at `points` in `color`.
    pub fn dots(points: Vec<[f64; 2]>, color: [u8; 3]) -> Self {
        Self {
            dots: true,
            ..Self::line(points, color)
        }
    }
}

/// Draws a world from above: grass (light green sparse, dark green dense), tree canopies
/// outlined and trunks brown, bushes olive, people magenta, the start as a blue disc and the
/// goal as a red one, a 1 m grid, and `tracks` on top.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TopView {
    /// Pixels a metre (default 40).
    pub px_per_m: f64,
    /// Margin around the world's extent, m (default 1.5).
    pub margin: f64,
}

impl Default for TopView {
    fn default() -> Self {
        Self {
            px_per_m: 40.0,
            margin: 1.5,
        }
    }
}

impl TopView {
    /// The picture.
    ///
    /// # Examples
    /// ```
    /// use vern_sim::{Scenario, TopView, Track};
    /// let world = Scenario::DenseGrassTrees.generate(1);
    /// let track = Track::line(vec![[0.0, 0.0], [3.0, 0.5]], [0, 0, 255]);
    /// let img = TopView::default().render(&world, &[track]);
    /// assert!(img.width() > 400);
    /// ```
    pub fn render(&self, world: &World, tracks: &[Track]) -> RgbImage {
        let e = world.extent(self.margin);
        // Clip huge worlds (a 26 m band) to a sensible picture around start and goal.
        let e = [
            e[0].max(world.start.x.min(world.goal.x) - 8.0),
            e[1].max(world.start.y.min(world.goal.y) - 8.0),
            e[2].min(world.start.x.max(world.goal.x) + 8.0),
            e[3].min(world.start.y.max(world.goal.y) + 8.0),
        ];
        let k = self.px_per_m.clamp(1.0, 400.0);
        let w = (((e[2] - e[0]) * k).ceil() as u32).clamp(1, 8000);
        let h = (((e[3] - e[1]) * k).ceil() as u32).clamp(1, 8000);
        let mut img = RgbImage::from_pixel(w, h, Rgb([236, 230, 214]));
        let to_world = |u: u32, v: u32| (e[0] + (u as f64 + 0.5) / k, e[3] - (v as f64 + 0.5) / k);
        let to_px = |x: f64, y: f64| ((x - e[0]) * k, (e[3] - y) * k);
        // Grass first, then the 1 m grid, then solids.
        for v in 0..h {
            for u in 0..w {
                let (x, y) = to_world(u, v);
                if let Some(g) = world.grass_at(x, y) {
                    let c = match g.density {
                        GrassDensity::Sparse => [178, 214, 140],
                        GrassDensity::Dense => [92, 156, 72],
                    };
                    img.put_pixel(u, v, Rgb(c));
                }
                // On the grid when the pixel spans a whole metre.
                let spans = |a: f64, b: f64| a.floor() != b.floor();
                let (xl, yt) = (e[0] + u as f64 / k, e[3] - v as f64 / k);
                if spans(xl, x + 0.5 / k) || spans(y - 0.5 / k, yt) {
                    let p = img.get_pixel_mut(u, v);
                    for ch in p.0.iter_mut() {
                        *ch = (*ch as f64 * 0.9) as u8;
                    }
                }
            }
        }
        for o in &world.objects {
            match o {
                Object::Tree(t) => {
                    let (cx, cy) = to_px(t.at[0], t.at[1]);
                    ring(&mut img, cx, cy, t.canopy_radius * k, [40, 96, 40]);
                    disc(&mut img, cx, cy, t.trunk_radius * k, [110, 70, 40]);
                }
                Object::Bush(b) => {
                    let (cx, cy) = to_px(b.at[0], b.at[1]);
                    disc(&mut img, cx, cy, b.radius * k, [128, 128, 40]);
                }
                Object::Person(p) => {
                    let (cx, cy) = to_px(p.at[0], p.at[1]);
                    disc(&mut img, cx, cy, p.radius * k, [200, 40, 170]);
                }
                Object::Grass(_) => {}
            }
        }
        let (sx, sy) = to_px(world.start.x, world.start.y);
        disc(&mut img, sx, sy, 0.25 * k, [40, 80, 220]);
        let (gx, gy) = to_px(world.goal.x, world.goal.y);
        disc(&mut img, gx, gy, 0.25 * k, [220, 40, 40]);
        for t in tracks.iter().filter(|t| t.dots) {
            for p in &t.points {
                let (x, y) = to_px(p[0], p[1]);
                put(&mut img, x as i64, y as i64, t.color);
            }
        }
        for t in tracks.iter().filter(|t| !t.dots) {
            for pair in t.points.windows(2) {
                let (a, b) = (to_px(pair[0][0], pair[0][1]), to_px(pair[1][0], pair[1][1]));
                line(&mut img, a, b, t.color, (k / 20.0).max(1.0));
            }
            if let Some(c) = t.collision {
                let (cx, cy) = to_px(c[0], c[1]);
                let s = 0.3 * k;
                line(&mut img, (cx - s, cy - s), (cx + s, cy + s), [0, 0, 0], 2.0);
                line(&mut img, (cx - s, cy + s), (cx + s, cy - s), [0, 0, 0], 2.0);
            }
        }
        img
    }

    /// Renders and writes a PNG.
    ///
    /// # Errors
    /// [`SimError::Image`] when the file cannot be written.
    pub fn save(&self, world: &World, tracks: &[Track], path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        self.render(world, tracks)
            .save(path)
            .map_err(|source| SimError::Image {
                path: path.to_owned(),
                source,
            })
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

/// Draws over the pixels of the disc that lie in the image only, so a disc far larger than the
/// picture costs no more than the picture.
fn disc(img: &mut RgbImage, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
    let r = r.max(1.5);
    let (w, h) = (img.width() as f64, img.height() as f64);
    let (x0, x1) = ((cx - r).floor().max(0.0), (cx + r).ceil().min(w - 1.0));
    let (y0, y1) = ((cy - r).floor().max(0.0), (cy + r).ceil().min(h - 1.0));
    // Also false for NaN.
    if !(x0 <= x1 && y0 <= y1) {
        return;
    }
    for y in y0 as i64..=y1 as i64 {
        for x in x0 as i64..=x1 as i64 {
            if (x as f64 + 0.5 - cx).hypot(y as f64 + 0.5 - cy) <= r {
                put(img, x, y, c);
            }
        }
    }
}

fn ring(img: &mut RgbImage, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
    let (w, h) = (img.width() as f64, img.height() as f64);
    let outside = cx + r < -1.0 || cx - r > w + 1.0 || cy + r < -1.0 || cy - r > h + 1.0;
    if outside || !(cx.is_finite() && cy.is_finite() && r.is_finite()) {
        return;
    }
    // A segment every 1/8 px of radius, at most 4096 (each segment is clipped to the image).
    let n = (r * 8.0).clamp(16.0, 4096.0) as usize;
    for i in 0..n {
        let a = i as f64 * core::f64::consts::TAU / n as f64;
        let b = (i + 1) as f64 * core::f64::consts::TAU / n as f64;
        line(
            img,
            (cx + r * a.cos(), cy + r * a.sin()),
            (cx + r * b.cos(), cy + r * b.sin()),
            c,
            1.0,
        );
    }
}

/// The part of segment `a`-`b` inside `[lo, hi]` on both axes (Liang-Barsky), if any.
fn clip(a: (f64, f64), b: (f64, f64), lo: f64, hi: (f64, f64)) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - lo),
        (dx, hi.0 - a.0),
        (-dy, a.1 - lo),
        (dy, hi.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    // Also false for NaN.
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: [u8; 3], width: f64) {
    let half = (width / 2.0).max(0.5);
    let m = half + 1.0;
    let hi = (img.width() as f64 + m, img.height() as f64 + m);
    let Some((a, b)) = clip(a, b, -m, hi) else {
        return;
    };
    let len = (b.0 - a.0).hypot(b.1 - a.1);
    let n = (len * 2.0).ceil().max(1.0) as usize;
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        for dy in (-half).floor() as i64..=half.ceil() as i64 {
            for dx in (-half).floor() as i64..=half.ceil() as i64 {
                if ((dx * dx + dy * dy) as f64) <= half * half + 0.25 {
                    put(img, x as i64 + dx, y as i64 + dy, c);
                }
            }
        }
    }
}
