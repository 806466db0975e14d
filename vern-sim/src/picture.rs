//! Pictures of a world from above, with trajectories.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::error::{Result, SimError};
use crate::world::{GrassDensity, Object, World};

/// How a [`Track`]'s points are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackStyle {
    /// A line through the points, 1/20 m wide.
    Line,
    /// A line three times as wide, for a stretch drawn over a [`TrackStyle::Line`].
    Wide,
    /// A dot at each point (a lidar scan, say).
    Dots,
    /// A ring of 0.25 m radius around each point (where something happened).
    Rings,
    /// A cross 0.4 m wide at each point.
    Crosses,
}

/// What to draw over a world: world-frame points in a colour and style, and where the path
/// ended badly.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// The points, m.
    pub points: Vec<[f64; 2]>,
    /// RGB colour.
    pub color: [u8; 3],
    /// Where it collided, if it did (drawn as a black cross).
    pub collision: Option<[f64; 2]>,
    /// How the points are drawn.
    pub style: TrackStyle,
}

impl Track {
    /// A line through `points` in `color`.
    pub fn line(points: Vec<[f64; 2]>, color: [u8; 3]) -> Self {
        Self {
            points,
            color,
            collision: None,
            style: TrackStyle::Line,
        }
    }

    /// `points` in `color`, drawn in `style`.
    pub fn styled(points: Vec<[f64; 2]>, color: [u8; 3], style: TrackStyle) -> Self {
        Self {
            style,
            ..Self::line(points, color)
        }
    }

    /// Dots at `points` in `color`.
    pub fn dots(points: Vec<[f64; 2]>, color: [u8; 3]) -> Self {
        Self::styled(points, color, TrackStyle::Dots)
    }
}

/// Draws a world from above: grass (light green sparse, dark green dense), tree canopies
/// outlined and trunks brown, bushes olive, people magenta, the start as a blue disc and the
/// goal as a red one, a 1 m grid, and `tracks` on top ([`TopView::LEGEND`] names the
/// colours).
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
    /// Bare ground.
    pub const GROUND: [u8; 3] = [236, 230, 214];
    /// Sparse grass.
    pub const SPARSE_GRASS: [u8; 3] = [178, 214, 140];
    /// Dense grass.
    pub const DENSE_GRASS: [u8; 3] = [92, 156, 72];
    /// A tree's canopy, drawn as its outline.
    pub const CANOPY: [u8; 3] = [40, 96, 40];
    /// A tree's trunk.
    pub const TRUNK: [u8; 3] = [110, 70, 40];
    /// A bush.
    pub const BUSH: [u8; 3] = [128, 128, 40];
    /// A person.
    pub const PERSON: [u8; 3] = [200, 40, 170];
    /// The start.
    pub const START: [u8; 3] = [40, 80, 220];
    /// The goal.
    pub const GOAL: [u8; 3] = [220, 40, 40];
    /// Every colour of the world's picture with what it shows, for a legend.
    pub const LEGEND: [(&'static str, [u8; 3]); 9] = [
        ("ground", Self::GROUND),
        ("sparse grass", Self::SPARSE_GRASS),
        ("dense grass", Self::DENSE_GRASS),
        ("tree canopy (outline)", Self::CANOPY),
        ("tree trunk", Self::TRUNK),
        ("bush", Self::BUSH),
        ("person", Self::PERSON),
        ("start", Self::START),
        ("goal", Self::GOAL),
    ];

    /// Pixels a metre in the picture: [`TopView::px_per_m`] held to 1..400.
    pub fn scale(&self) -> f64 {
        self.px_per_m.clamp(1.0, 400.0)
    }

    /// The world-frame window `[x_min, y_min, x_max, y_max]` the picture shows: the world's
    /// extent with the margin, cut to 8 m around the start and the goal.
    fn window(&self, world: &World) -> [f64; 4] {
        let e = world.extent(self.margin);
        // Clip huge worlds (a 26 m band) to a sensible picture around start and goal.
        [
            e[0].max(world.start.x.min(world.goal.x) - 8.0),
            e[1].max(world.start.y.min(world.goal.y) - 8.0),
            e[2].min(world.start.x.max(world.goal.x) + 8.0),
            e[3].min(world.start.y.max(world.goal.y) + 8.0),
        ]
    }

    /// Where the world-frame point `(x, y)` falls in [`TopView::render`]'s picture of
    /// `world`, in pixels from its top left corner (+y is up in the picture).
    ///
    /// # Examples
    /// ```
    /// use vern_sim::{Scenario, TopView};
    /// let world = Scenario::DenseGrassTrees.generate(1);
    /// let view = TopView::default();
    /// let (u, v) = view.pixel_of(&world, world.start.x, world.start.y);
    /// let img = view.render(&world, &[]);
    /// assert_eq!(img.get_pixel(u as u32, v as u32).0, TopView::START);
    /// ```
    pub fn pixel_of(&self, world: &World, x: f64, y: f64) -> (f64, f64) {
        let e = self.window(world);
        let k = self.scale();
        ((x - e[0]) * k, (e[3] - y) * k)
    }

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
        let e = self.window(world);
        let k = self.scale();
        let w = (((e[2] - e[0]) * k).ceil() as u32).clamp(1, 8000);
        let h = (((e[3] - e[1]) * k).ceil() as u32).clamp(1, 8000);
        let mut img = RgbImage::from_pixel(w, h, Rgb(Self::GROUND));
        let to_world = |u: u32, v: u32| (e[0] + (u as f64 + 0.5) / k, e[3] - (v as f64 + 0.5) / k);
        let to_px = |x: f64, y: f64| ((x - e[0]) * k, (e[3] - y) * k);
        // Grass first, then the 1 m grid, then solids.
        for v in 0..h {
            for u in 0..w {
                let (x, y) = to_world(u, v);
                if let Some(g) = world.grass_at(x, y) {
                    let c = match g.density {
                        GrassDensity::Sparse => Self::SPARSE_GRASS,
                        GrassDensity::Dense => Self::DENSE_GRASS,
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
                    ring(&mut img, cx, cy, t.canopy_radius * k, Self::CANOPY);
                    disc(&mut img, cx, cy, t.trunk_radius * k, Self::TRUNK);
                }
                Object::Bush(b) => {
                    let (cx, cy) = to_px(b.at[0], b.at[1]);
                    disc(&mut img, cx, cy, b.radius * k, Self::BUSH);
                }
                Object::Person(p) => {
                    let (cx, cy) = to_px(p.at[0], p.at[1]);
                    disc(&mut img, cx, cy, p.radius * k, Self::PERSON);
                }
                Object::Grass(_) => {}
            }
        }
        let (sx, sy) = to_px(world.start.x, world.start.y);
        disc(&mut img, sx, sy, 0.25 * k, Self::START);
        let (gx, gy) = to_px(world.goal.x, world.goal.y);
        disc(&mut img, gx, gy, 0.25 * k, Self::GOAL);
        let by = |style: TrackStyle| tracks.iter().filter(move |t| t.style == style);
        for t in by(TrackStyle::Dots) {
            for p in &t.points {
                let (x, y) = to_px(p[0], p[1]);
                put(&mut img, x as i64, y as i64, t.color);
            }
        }
        let width = (k / 20.0).max(1.0);
        for (style, w) in [(TrackStyle::Line, width), (TrackStyle::Wide, 3.0 * width)] {
            for t in by(style) {
                for pair in t.points.windows(2) {
                    let (a, b) = (to_px(pair[0][0], pair[0][1]), to_px(pair[1][0], pair[1][1]));
                    line(&mut img, a, b, t.color, w);
                }
            }
        }
        for t in by(TrackStyle::Rings) {
            for p in &t.points {
                let (x, y) = to_px(p[0], p[1]);
                for dr in [-0.5, 0.0, 0.5] {
                    ring(&mut img, x, y, 0.25 * k + dr, t.color);
                }
            }
        }
        for t in by(TrackStyle::Crosses) {
            for p in &t.points {
                cross(&mut img, to_px(p[0], p[1]), 0.2 * k, t.color);
            }
        }
        for c in tracks.iter().filter_map(|t| t.collision) {
            cross(&mut img, to_px(c[0], c[1]), 0.3 * k, [0, 0, 0]);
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

/// A cross of half-width `s` px at `c`, 2 px thick.
fn cross(img: &mut RgbImage, c: (f64, f64), s: f64, color: [u8; 3]) {
    let (cx, cy) = c;
    line(img, (cx - s, cy - s), (cx + s, cy + s), color, 2.0);
    line(img, (cx - s, cy + s), (cx + s, cy - s), color, 2.0);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    fn count(img: &RgbImage, c: [u8; 3]) -> usize {
        img.pixels().filter(|p| p.0 == c).count()
    }

    #[test]
    fn each_style_draws_its_colour_and_a_wide_line_covers_more_than_a_line() {
        let world = Scenario::DenseGrassTrees.generate(1);
        let view = TopView::default();
        let c = [1, 2, 3];
        let pts = vec![[0.0, 0.0], [2.0, 0.0]];
        let drawn = |style| {
            count(
                &view.render(&world, &[Track::styled(pts.clone(), c, style)]),
                c,
            )
        };
        let (line, wide) = (drawn(TrackStyle::Line), drawn(TrackStyle::Wide));
        // 2 m at 40 px a metre, 2 px and 6 px wide.
        assert!(line >= 80 && wide >= 2 * line, "{line} {wide}");
        for style in [TrackStyle::Dots, TrackStyle::Rings, TrackStyle::Crosses] {
            assert!(drawn(style) > 0, "{style:?}");
        }
        // A ring of 0.25 m: its pixels lie 10 px from its centre, none at the centre.
        let img = view.render(
            &world,
            &[Track::styled(vec![[1.0, 1.0]], c, TrackStyle::Rings)],
        );
        let centre = view.pixel_of(&world, 1.0, 1.0);
        assert_ne!(img.get_pixel(centre.0 as u32, centre.1 as u32).0, c);
        assert!(
            img.enumerate_pixels()
                .filter(|p| p.2.0 == c)
                .all(|(x, y, _)| {
                    let r = (x as f64 + 0.5 - centre.0).hypot(y as f64 + 0.5 - centre.1);
                    (8.0..12.5).contains(&r)
                })
        );
    }

    #[test]
    fn the_legends_colours_are_the_ones_the_world_is_drawn_in() {
        // This world has grass and trees, and no bush or person.
        let world = Scenario::DenseGrassTrees.generate(1);
        let img = TopView::default().render(&world, &[]);
        for (label, c) in TopView::LEGEND {
            let absent = ["person", "bush"].contains(&label);
            assert_eq!(count(&img, c) > 0, !absent, "{label}");
        }
    }
}
