//! Pictures that explain themselves: a title above the picture, a legend beside it naming
//! every colour and line, and a scale bar of 1 m (or the smallest of 2, 5, 10 m at least
//! 30 px long) below it.

use image::{Rgb, RgbImage};
use vern_classify::report::{draw_text, fill, text_width};

/// How a legend entry shows what it names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Swatch {
    /// A filled square: an area of that colour.
    Fill([u8; 3]),
    /// A thin line: a path.
    Line([u8; 3]),
    /// A wide line: a stretch of a path drawn over it.
    Wide([u8; 3]),
    /// A ring: a place where something happened.
    Ring([u8; 3]),
    /// A cross: a place where something happened.
    Cross([u8; 3]),
    /// A square's outline: the outline of a set of cells.
    Outline([u8; 3]),
    /// A small dot: a point marked on a cost map.
    Dot([u8; 3]),
}

/// One line of a legend.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LegendEntry {
    /// What it names.
    pub label: String,
    /// How it shows.
    pub swatch: Swatch,
}

impl LegendEntry {
    /// An entry `label` shown by `swatch`.
    pub fn new(label: impl Into<String>, swatch: Swatch) -> Self {
        Self {
            label: label.into(),
            swatch,
        }
    }
}

const INK: [u8; 3] = [25, 25, 25];
const PAPER: [u8; 3] = [255, 255, 255];
const FONT: u32 = 2;
const LINE_H: u32 = 18;
const PAD: u32 = 8;
const SWATCH_W: u32 = 26;

/// The length of the scale bar in metres: 1 m, or the smallest of 2, 5 and 10 m that is at
/// least 30 px long at `px_per_m`.
///
/// # Examples
/// ```
/// assert_eq!(vern_eval::figure::scale_bar_metres(40.0), 1.0);
/// assert_eq!(vern_eval::figure::scale_bar_metres(10.0), 5.0);
/// ```
pub fn scale_bar_metres(px_per_m: f64) -> f64 {
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .find(|m| m * px_per_m >= 30.0)
        .unwrap_or(10.0)
}

/// `picture` on a white canvas with `title` (a line per `\n`) above it, the scale bar of
/// [`scale_bar_metres`] below it and `legend` to its right.
///
/// # Examples
/// ```
/// use image::RgbImage;
/// use vern_eval::figure::{LegendEntry, Swatch, framed};
/// let picture = RgbImage::new(200, 100);
/// let legend = [LegendEntry::new("path", Swatch::Line([0, 0, 255]))];
/// let figure = framed(&picture, "world 1\ntrial 0", 40.0, &legend);
/// assert!(figure.width() > 200 && figure.height() > 100);
/// ```
pub fn framed(picture: &RgbImage, title: &str, px_per_m: f64, legend: &[LegendEntry]) -> RgbImage {
    let lines: Vec<&str> = title.lines().collect();
    let (pw, ph) = picture.dimensions();
    let top = PAD + lines.len() as u32 * LINE_H + PAD / 2;
    let legend_w = legend
        .iter()
        .map(|e| SWATCH_W + PAD + text_width(&e.label, FONT))
        .max()
        .unwrap_or(0);
    let title_w = lines.iter().map(|l| text_width(l, FONT)).max().unwrap_or(0);
    let legend_x = PAD + pw + 2 * PAD;
    let w = (legend_x + legend_w + PAD).max(2 * PAD + title_w);
    let bar_y = top + ph + PAD;
    let h = (bar_y + LINE_H + PAD).max(top + legend.len() as u32 * LINE_H + PAD);
    let mut img = RgbImage::from_pixel(w, h, Rgb(PAPER));
    for (i, l) in lines.iter().enumerate() {
        draw_text(&mut img, PAD, PAD + i as u32 * LINE_H, l, FONT, INK, None);
    }
    image::imageops::replace(&mut img, picture, PAD as i64, top as i64);
    // The scale bar: a black bar with end ticks, its length in metres beside it.
    if px_per_m.is_finite() && px_per_m > 0.0 {
        let m = scale_bar_metres(px_per_m);
        let len = ((m * px_per_m).round() as u32).clamp(1, pw.max(1));
        fill(&mut img, PAD, bar_y + 6, len, 3, INK);
        fill(&mut img, PAD, bar_y, 2, 15, INK);
        fill(&mut img, PAD + len.saturating_sub(2), bar_y, 2, 15, INK);
        draw_text(
            &mut img,
            PAD + len + PAD,
            bar_y,
            &format!("{m} m"),
            FONT,
            INK,
            None,
        );
    }
    for (i, e) in legend.iter().enumerate() {
        let y = top + i as u32 * LINE_H;
        draw_swatch(&mut img, legend_x, y + 1, e.swatch);
        draw_text(
            &mut img,
            legend_x + SWATCH_W + PAD,
            y,
            &e.label,
            FONT,
            INK,
            None,
        );
    }
    img
}

/// `text` in the figures' ink and font, its top-left corner at (`x`, `y`).
pub fn draw_label(img: &mut RgbImage, x: u32, y: u32, text: &str) {
    draw_text(img, x, y, text, FONT, INK, None);
}

/// Pictures side by side, `gap` pixels apart, on white, their tops aligned.
///
/// # Examples
/// ```
/// use image::RgbImage;
/// let strip = vern_eval::figure::side_by_side(&[RgbImage::new(10, 5), RgbImage::new(20, 8)], 4);
/// assert_eq!(strip.dimensions(), (34, 8));
/// ```
pub fn side_by_side(pictures: &[RgbImage], gap: u32) -> RgbImage {
    let n = pictures.len() as u32;
    let w = pictures.iter().map(|p| p.width()).sum::<u32>() + n.saturating_sub(1) * gap;
    let h = pictures.iter().map(|p| p.height()).max().unwrap_or(0);
    let mut strip = RgbImage::from_pixel(w.max(1), h.max(1), Rgb(PAPER));
    let mut x = 0i64;
    for p in pictures {
        image::imageops::replace(&mut strip, p, x, 0);
        x += (p.width() + gap) as i64;
    }
    strip
}

/// Draws `swatch` in a 26 x 14 px box at `(u, v)`.
fn draw_swatch(img: &mut RgbImage, u: u32, v: u32, swatch: Swatch) {
    let (w, h) = (SWATCH_W - 4, 14);
    match swatch {
        Swatch::Fill(c) => {
            fill(img, u, v, w, h, c);
            // A hairline so that a colour close to the paper still shows its box.
            outline(img, u, v, w, h, [150, 150, 150]);
        }
        Swatch::Line(c) => fill(img, u, v + h / 2 - 1, w, 2, c),
        Swatch::Wide(c) => fill(img, u, v + h / 2 - 3, w, 6, c),
        Swatch::Outline(c) => {
            outline(img, u, v, w, h, c);
            outline(img, u + 1, v + 1, w - 2, h - 2, c);
        }
        Swatch::Dot(c) => fill(img, u + w / 2 - 2, v + h / 2 - 2, 5, 5, c),
        Swatch::Ring(c) | Swatch::Cross(c) => {
            let (cx, cy, r) = (u as f64 + w as f64 / 2.0, v as f64 + h as f64 / 2.0, 6.0);
            for dy in -8i32..=8 {
                for dx in -8i32..=8 {
                    let (x, y) = (dx as f64 + 0.5, dy as f64 + 0.5);
                    let on = match swatch {
                        Swatch::Ring(_) => (x.hypot(y) - r).abs() < 1.0,
                        _ => (x.abs() - y.abs()).abs() < 1.2 && x.abs() <= r,
                    };
                    let (px, py) = (cx as i64 + dx as i64, cy as i64 + dy as i64);
                    if on && px >= 0 && py >= 0 {
                        fill(img, px as u32, py as u32, 1, 1, c);
                    }
                }
            }
        }
    }
}

fn outline(img: &mut RgbImage, u: u32, v: u32, w: u32, h: u32, c: [u8; 3]) {
    vern_classify::report::outline(img, (u, v, u + w, v + h), 1, c);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(img: &RgbImage, c: [u8; 3]) -> usize {
        img.pixels().filter(|p| p.0 == c).count()
    }

    #[test]
    fn a_framed_picture_keeps_the_picture_and_draws_the_bar_the_legend_and_the_title() {
        let picture = RgbImage::from_pixel(120, 60, Rgb([10, 200, 10]));
        let legend = [
            LegendEntry::new("grass", Swatch::Fill([1, 2, 3])),
            LegendEntry::new("path", Swatch::Line([4, 5, 6])),
            LegendEntry::new("bump", Swatch::Ring([7, 8, 9])),
        ];
        let fig = framed(&picture, "a title\nsecond line", 40.0, &legend);
        // The whole picture is there, untouched.
        assert_eq!(count(&fig, [10, 200, 10]), 120 * 60);
        // Each swatch drew its colour.
        for c in [[1, 2, 3], [4, 5, 6], [7, 8, 9]] {
            assert!(count(&fig, c) > 0, "{c:?} missing");
        }
        // The bar is 40 px (1 m) long: its 3 px row of ink starts at the left margin.
        let top = PAD + 2 * LINE_H + PAD / 2;
        let bar_y = top + 60 + PAD + 6;
        let ink: Vec<u32> = (0..fig.width())
            .filter(|&x| fig.get_pixel(x, bar_y + 1).0 == INK)
            .collect();
        assert_eq!(ink.first(), Some(&PAD));
        assert!(ink.contains(&(PAD + 39)) && !ink.contains(&(PAD + 40)));
        // The title's two lines: ink in both text rows above the picture.
        for row in [PAD + 2, PAD + LINE_H + 2] {
            assert!((0..fig.width()).any(|x| fig.get_pixel(x, row).0 == INK));
        }
    }

    #[test]
    fn the_scale_bar_grows_when_a_metre_is_too_short_to_read() {
        assert_eq!(scale_bar_metres(30.0), 1.0);
        assert_eq!(scale_bar_metres(29.0), 2.0);
        assert_eq!(scale_bar_metres(5.0), 10.0);
        assert_eq!(scale_bar_metres(1.0), 10.0);
    }
}
