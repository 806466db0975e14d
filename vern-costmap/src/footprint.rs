//! Tile footprints `Q^C_i`: the cost-map cells that tile `i` of the image sees on the ground
//! (VERN, Sec. V-B, Eq. 3: `Q^C_i = {(row, col) | reg(C(row, col)) = reg(H(Q_i))}`).
//!
//! A cell belongs to tile `i` when its centre, projected into the image through the ground
//! homography, falls inside the tile's pixel rectangle, and its ground distance from the point
//! below the camera is within the camera's maximum range. Because the homography maps the
//! ground in front of the camera one-to-one onto the image below the horizon, this is the
//! rasterisation of the tile rectangle projected onto the ground, with pixel rows beyond the
//! maximum range (rows at or above the horizon included) clipped at that range. The tiles'
//! rectangles are disjoint, so a cell belongs to at most one tile. Footprints depend only on the
//! camera and the two grids, so they are computed once and reused every frame.

use nalgebra::Point2;
use vern_core::{Cell, GridGeometry, TileGrid};

use crate::camera::Camera;
use crate::error::{CostmapError, Result};

/// What a tile sees of the ground.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FootprintStatus {
    /// The tile sees this many cells of the cost map.
    Sees(usize),
    /// The tile sees no ground within the camera's range on the cost map (it looks at the sky
    /// or beyond the range); its cells are left to the lidar layers alone.
    NoGroundInRange,
}

/// The cost-map footprints of every tile of a tile grid, for one camera and one grid geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct TileFootprints {
    tiles: TileGrid,
    geometry: GridGeometry,
    cells: Vec<Vec<u32>>,
    owner: Vec<u16>,
}

/// The owner value of a cell that no tile sees.
const NO_TILE: u16 = u16::MAX;

impl TileFootprints {
    /// Computes the footprints of `tiles` seen by `camera` on the egocentric grid `geometry`.
    ///
    /// # Errors
    /// [`CostmapError::Core`] when the camera's image is too small for the tile grid;
    /// [`CostmapError::InvalidConfig`] for a tile grid of 65535 tiles or more.
    ///
    /// # Examples
    /// ```
    /// use vern_core::{GridGeometry, TileGrid};
    /// use vern_costmap::{Camera, FootprintStatus, TileFootprints};
    /// let geometry = GridGeometry::centered(200, 200, 0.05)?;
    /// let fp = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry)?;
    /// for i in 0..4 {
    ///     assert!(matches!(fp.status(i), FootprintStatus::Sees(n) if n > 100));
    /// }
    /// // The cell 3 m straight ahead is seen by a top tile (Q1 or Q2).
    /// let cell = geometry.cell_of(nalgebra::Point2::new(3.0, 0.1)).unwrap();
    /// assert_eq!(fp.tile_of(cell), Some(0));
    /// # Ok::<(), vern_costmap::CostmapError>(())
    /// ```
    pub fn compute(camera: &Camera, tiles: TileGrid, geometry: &GridGeometry) -> Result<Self> {
        if tiles.len() >= NO_TILE as usize {
            return Err(CostmapError::InvalidConfig {
                field: "tiles",
                value: tiles.len() as f64,
                reason: "at most 65534 tiles",
            });
        }
        let intr = camera.intrinsics();
        let mut rects = Vec::with_capacity(tiles.len());
        for i in 0..tiles.len() {
            rects.extend(tiles.tile_rect(i, intr.width, intr.height)?);
        }
        let h = camera.homography();
        let foot = camera.pose().translation.vector;
        let range2 = camera.max_range() * camera.max_range();
        let (w, hgt) = (intr.width as f64, intr.height as f64);
        let mut cells = vec![Vec::new(); tiles.len()];
        let mut owner = vec![NO_TILE; geometry.len()];
        for (i, slot) in owner.iter_mut().enumerate() {
            let Some(centre) = geometry.cell(i).and_then(|c| geometry.cell_center(c)) else {
                continue;
            };
            let (dx, dy) = (centre.x - foot.x, centre.y - foot.y);
            if dx * dx + dy * dy > range2 {
                continue;
            }
            let Some((u, v)) = h.ground_to_pixel(Point2::new(centre.x, centre.y)) else {
                continue;
            };
            if !(u >= 0.0 && u < w && v >= 0.0 && v < hgt) {
                continue;
            }
            // The tile whose rectangle holds the pixel; the even split puts it within one of
            // the estimate.
            let c0 = ((u * tiles.cols() as f64 / w) as usize).min(tiles.cols() - 1);
            let r0 = ((v * tiles.rows() as f64 / hgt) as usize).min(tiles.rows() - 1);
            let found = [0isize, -1, 1]
                .iter()
                .flat_map(|&dr| [0isize, -1, 1].map(move |dc| (dr, dc)))
                .find_map(|(dr, dc)| {
                    let r = r0.checked_add_signed(dr)?;
                    let c = c0.checked_add_signed(dc)?;
                    let t = tiles.index(r, c)?;
                    rects[t].contains(u, v).then_some(t)
                });
            if let Some(t) = found {
                *slot = t as u16;
                cells[t].push(i as u32);
            }
        }
        Ok(Self {
            tiles,
            geometry: *geometry,
            cells,
            owner,
        })
    }

    /// The tile grid.
    pub fn tiles(&self) -> TileGrid {
        self.tiles
    }

    /// The cost-map geometry.
    pub fn geometry(&self) -> &GridGeometry {
        &self.geometry
    }

    /// Row-major indices of the cells tile `tile` sees (empty for a tile off the grid).
    pub fn cell_indices(&self, tile: usize) -> &[u32] {
        self.cells.get(tile).map_or(&[], Vec::as_slice)
    }

    /// The cells tile `tile` sees.
    pub fn cells(&self, tile: usize) -> impl Iterator<Item = Cell> + '_ {
        self.cell_indices(tile)
            .iter()
            .filter_map(|&i| self.geometry.cell(i as usize))
    }

    /// What tile `tile` sees.
    pub fn status(&self, tile: usize) -> FootprintStatus {
        match self.cell_indices(tile).len() {
            0 => FootprintStatus::NoGroundInRange,
            n => FootprintStatus::Sees(n),
        }
    }

    /// The tile that sees `cell`, `None` when no tile does.
    pub fn tile_of(&self, cell: Cell) -> Option<usize> {
        self.geometry
            .index(cell)
            .and_then(|i| self.tile_of_index(i))
    }

    /// The tile that sees the cell of row-major index `i`, `None` when no tile does.
    #[inline]
    pub fn tile_of_index(&self, i: usize) -> Option<usize> {
        match self.owner.get(i) {
            Some(&t) if t != NO_TILE => Some(t as usize),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::PinholeIntrinsics;

    #[test]
    fn camera_looking_at_the_sky_sees_nothing() {
        let cam =
            Camera::forward(PinholeIntrinsics::default(), [0.0, 0.0, 0.6], -0.8, 5.0).unwrap();
        let g = GridGeometry::centered(100, 100, 0.1).unwrap();
        let fp = TileFootprints::compute(&cam, TileGrid::QUADRANTS, &g).unwrap();
        for i in 0..4 {
            assert_eq!(fp.status(i), FootprintStatus::NoGroundInRange);
        }
    }

    #[test]
    fn level_camera_top_tiles_clipped_at_range() {
        // A level camera: the top half is at or above the horizon and sees nothing; the bottom
        // half sees ground up to the clipping range.
        let cam = Camera::forward(PinholeIntrinsics::default(), [0.0, 0.0, 0.6], 0.0, 3.0).unwrap();
        let g = GridGeometry::centered(200, 200, 0.05).unwrap();
        let fp = TileFootprints::compute(&cam, TileGrid::QUADRANTS, &g).unwrap();
        assert_eq!(fp.status(0), FootprintStatus::NoGroundInRange);
        assert_eq!(fp.status(1), FootprintStatus::NoGroundInRange);
        for t in [2, 3] {
            assert!(matches!(fp.status(t), FootprintStatus::Sees(n) if n > 0));
            for c in fp.cells(t) {
                let p = g.cell_center(c).unwrap();
                assert!(p.x.hypot(p.y) <= 3.0 + 1e-9);
            }
        }
        // Q3 (bottom-left) sees the left (+y) side.
        let y_mean = |t| {
            let v: Vec<f64> = fp.cells(t).map(|c| g.cell_center(c).unwrap().y).collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        assert!(y_mean(2) > 0.0 && y_mean(3) < 0.0);
    }

    #[test]
    fn footprints_are_disjoint_and_consistent() {
        let g = GridGeometry::centered(120, 120, 0.05).unwrap();
        let tiles = TileGrid::new(3, 4).unwrap();
        let fp = TileFootprints::compute(&Camera::default(), tiles, &g).unwrap();
        let mut seen = vec![false; g.len()];
        for t in 0..tiles.len() {
            for &i in fp.cell_indices(t) {
                assert!(!seen[i as usize]);
                seen[i as usize] = true;
                assert_eq!(fp.tile_of_index(i as usize), Some(t));
            }
        }
    }
}
