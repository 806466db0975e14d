//! Pictures of cost-map layers: one colour scale for every layer.
//!
//! Free cells are near white; pliable costs (up to the largest pliable cost of the clear()
//! weights) are shades of green, darker as they rise; costs between that and the lethal
//! threshold are amber; non-pliable costs (from the lethal threshold to 100) run from orange to
//! dark red; `INFINITY` (unsafe) is black; NaN (unknown) is grey. Row 0 of a grid is its lowest
//! y, so the picture is flipped to put +y at the top, as a map is drawn.

use std::path::Path;

use image::{Rgb, RgbImage};
use nalgebra::Point2;
use vern_core::{Grid, GridGeometry};

use crate::clear::ClearWeights;
use crate::error::Result;

/// Maps a cost (on the `C_VA` scale, 0 to 100) to a colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColorScale {
    /// The largest pliable cost; `(0, pliable_max]` is green.
    pub pliable_max: f32,
    /// The lethal threshold; `[lethal, 100]` runs from orange to red.
    pub lethal: f32,
}

impl Default for ColorScale {
    fn default() -> Self {
        Self::from_weights(&ClearWeights::default())
    }
}

fn lerp(a: [u8; 3], b: [u8; 3], t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2].map(|k| (a[k] as f32 + (b[k] as f32 - a[k] as f32) * t).round() as u8)
}

impl ColorScale {
    /// Free space.
    pub const FREE: [u8; 3] = [246, 246, 240];
    /// Unsafe (`INFINITY`).
    pub const LETHAL: [u8; 3] = [15, 15, 15];
    /// Unknown (NaN).
    pub const UNKNOWN: [u8; 3] = [140, 140, 150];

    /// The scale of a set of clear() weights: pliable up to
    /// [`ClearWeights::pliable_max_cost`], non-pliable from [`ClearWeights::lethal_threshold`].
    pub fn from_weights(w: &ClearWeights) -> Self {
        Self {
            pliable_max: w.pliable_max_cost(),
            lethal: w.lethal_threshold(),
        }
    }

    /// Sample colours of the scale with the cost each shows, for a legend: free, two pliable
    /// costs, the amber band's middle, the lethal threshold, 100, unsafe and unknown.
    ///
    /// # Examples
    /// ```
    /// let s = vern_costmap::ColorScale::default();
    /// let legend = s.legend();
    /// assert_eq!(legend[0], ("free: 0".to_owned(), vern_costmap::ColorScale::FREE));
    /// assert!(legend.iter().all(|(label, _)| !label.is_empty()));
    /// ```
    pub fn legend(&self) -> Vec<(String, [u8; 3])> {
        let (p, l) = (self.pliable_max, self.lethal);
        let mut entries = vec![("free: 0".to_owned(), Self::FREE)];
        if p > 0.0 {
            for c in [p / 4.0, p] {
                entries.push((format!("pliable: {c:.0}"), self.color(c)));
            }
        }
        if l > p {
            let c = (p + l) / 2.0;
            entries.push((format!("between: {c:.0}"), self.color(c)));
        }
        entries.push((format!("non-pliable: {l:.0}"), self.color(l)));
        entries.push(("non-pliable: 100".to_owned(), self.color(100.0)));
        entries.push(("unsafe: infinite".to_owned(), Self::LETHAL));
        entries.push(("unknown: nan".to_owned(), Self::UNKNOWN));
        entries
    }

    /// The colour of `cost`.
    ///
    /// # Examples
    /// ```
    /// let s = vern_costmap::ColorScale::default();
    /// assert_eq!(s.color(0.0), vern_costmap::ColorScale::FREE);
    /// assert_eq!(s.color(f32::INFINITY), vern_costmap::ColorScale::LETHAL);
    /// let [r, g, _] = s.color(10.0);
    /// assert!(g > r); // grass is green
    /// ```
    pub fn color(&self, cost: f32) -> [u8; 3] {
        if cost.is_nan() {
            Self::UNKNOWN
        } else if cost == f32::INFINITY {
            Self::LETHAL
        } else if cost <= 0.0 {
            Self::FREE
        } else if cost <= self.pliable_max {
            lerp(
                [196, 232, 178],
                [34, 120, 40],
                cost / self.pliable_max.max(f32::MIN_POSITIVE),
            )
        } else if cost < self.lethal {
            [232, 196, 72]
        } else {
            let span = (100.0 - self.lethal).max(f32::MIN_POSITIVE);
            lerp([244, 150, 50], [150, 16, 16], (cost - self.lethal) / span)
        }
    }
}

/// A picture of a layer, `px_per_cell` pixels a cell, that overlays can be drawn on.
#[derive(Clone, Debug)]
pub struct Picture {
    image: RgbImage,
    geometry: GridGeometry,
    px_per_cell: u32,
}

impl Picture {
    /// Draws `layer`, whose values run from 0 to `full_scale` (100 for `C_low` and `C_VA`, 300
    /// for `C_crit`), rescaled to 0..100 and coloured by `scale`.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Grid, GridGeometry};
    /// let layer = Grid::new(GridGeometry::centered(20, 10, 0.1).unwrap(), 0.0f32);
    /// let pic = vern_costmap::Picture::from_layer(&layer, 100.0, &Default::default(), 3);
    /// assert_eq!(pic.image().dimensions(), (60, 30));
    /// ```
    pub fn from_layer(
        layer: &Grid<f32>,
        full_scale: f32,
        scale: &ColorScale,
        px_per_cell: u32,
    ) -> Self {
        let k = px_per_cell.max(1);
        let (w, h) = (layer.width() as u32, layer.height() as u32);
        let to_pct = if full_scale > 0.0 && full_scale.is_finite() {
            100.0 / full_scale
        } else {
            1.0
        };
        let mut image = RgbImage::new(w * k, h * k);
        for (i, &v) in layer.data().iter().enumerate() {
            let (col, row) = ((i % layer.width()) as u32, (i / layer.width()) as u32);
            let v = if v.is_finite() { v * to_pct } else { v };
            let px = Rgb(scale.color(v));
            let top = (h - 1 - row) * k;
            for dy in 0..k {
                for dx in 0..k {
                    image.put_pixel(col * k + dx, top + dy, px);
                }
            }
        }
        Self {
            image,
            geometry: *layer.geometry(),
            px_per_cell: k,
        }
    }

    /// The picture.
    pub fn image(&self) -> &RgbImage {
        &self.image
    }

    /// Pixels a metre: pixels a cell over the layer's resolution.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{Grid, GridGeometry};
    /// let layer = Grid::new(GridGeometry::centered(20, 10, 0.05).unwrap(), 0.0f32);
    /// let pic = vern_costmap::Picture::from_layer(&layer, 100.0, &Default::default(), 2);
    /// assert!((pic.px_per_m() - 40.0).abs() < 1e-9);
    /// ```
    pub fn px_per_m(&self) -> f64 {
        self.px_per_cell as f64 / self.geometry.resolution()
    }

    /// Outlines a set of cells (row-major indices, as [`TileFootprints::cell_indices`](crate::TileFootprints::cell_indices)
    /// gives them): cells of the set with a neighbour outside it are drawn in `color`.
    pub fn outline(&mut self, cells: &[u32], color: [u8; 3]) {
        let n = self.geometry.len();
        let mut inside = vec![false; n];
        for &i in cells {
            if let Some(v) = inside.get_mut(i as usize) {
                *v = true;
            }
        }
        let (w, h) = (self.geometry.width(), self.geometry.height());
        for &i in cells {
            let i = i as usize;
            if i >= n {
                continue;
            }
            let (col, row) = (i % w, i / w);
            let edge = col == 0
                || row == 0
                || col + 1 == w
                || row + 1 == h
                || !inside[i - 1]
                || !inside[i + 1]
                || !inside[i - w]
                || !inside[i + w];
            if edge {
                self.fill_cell(col, row, color);
            }
        }
    }

    /// Draws a filled disc of `radius` metres at `point` (the grid's frame, m).
    pub fn mark(&mut self, point: Point2<f64>, radius: f64, color: [u8; 3]) {
        let res = self.geometry.resolution();
        let r = (radius / res).max(0.5);
        let Some(c) = self.geometry.cell_of(point) else {
            return;
        };
        let ri = r.ceil() as i64;
        for dr in -ri..=ri {
            for dc in -ri..=ri {
                if ((dr * dr + dc * dc) as f64) <= r * r
                    && let Some(cell) = self.geometry.cell_at(c.col as i64 + dc, c.row as i64 + dr)
                {
                    self.fill_cell(cell.col, cell.row, color);
                }
            }
        }
    }

    fn fill_cell(&mut self, col: usize, row: usize, color: [u8; 3]) {
        let k = self.px_per_cell;
        let top = (self.geometry.height() - 1 - row) as u32 * k;
        for dy in 0..k {
            for dx in 0..k {
                self.image
                    .put_pixel(col as u32 * k + dx, top + dy, Rgb(color));
            }
        }
    }

    /// Writes the picture as PNG.
    ///
    /// # Errors
    /// [`CostmapError::Image`](crate::CostmapError::Image) when the file cannot be written.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.image.save_with_format(path, image::ImageFormat::Png)?;
        Ok(())
    }
}
