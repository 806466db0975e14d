//! The vegetation-aware cost map `C_VA` (VERN, Sec. V-B, Eq. 5):
//! `C_VA(Q^C_i) = C_low(Q^C_i) * clear(kappa_i, h_i) / clear_max`.
//!
//! Per frame: `C_crit` from the slices; the height `h_i` of each tile over its footprint's
//! obstacle cells; `clear()` of each tile's class, confidence and height, divided by the global
//! maximum `clear_max` (so costs keep their order across frames); cells that no tile sees take
//! the class the [class memory](crate::ClassMemory) remembers for them, and cells never
//! classified keep `C_low`. Footprints computed with a body height
//! ([`TileFootprints::compute_with_body`]) give some cells a second tile, the one that shows
//! their obstacle's body: such a cell takes the costlier of the two tiles' `clear()` factors,
//! counts towards both tiles' heights, and the memory keeps the costlier verdict. Unsafe spots, kept in odom by the recovery behaviour, are drawn as
//! `INFINITY` after transforming them into the egocentric frame.

pub use vern_core::UnsafeSpot;
use vern_core::{Grid, Odom, Pose2, TileClassification, TileRegion};

use crate::clear::ClearWeights;
use crate::error::{CostmapError, Result, positive};
use crate::footprint::TileFootprints;
use crate::height::height_of_mean;
use crate::memory::{ClassMemory, MEMORY_HEIGHT_MAX, quantise};
use crate::slices::Slices;

/// How `C_VA` is built.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct VegetationConfig {
    /// The clear() weights (default: [`ClearWeights::default`]).
    pub weights: ClearWeights,
    /// Use the tiles' heights; `false` sets `h = 0` everywhere, the paper's "without height"
    /// ablation (default: `true`).
    pub use_height: bool,
    /// Seconds after which a remembered class fades; `None` turns the class memory off
    /// (default: `Some(60.0)`: longer than an entrapment in dense grass with its return and
    /// retry, after which a shorter memory left the grass behind the robot lethal).
    pub memory_fade_s: Option<f64>,
}

impl Default for VegetationConfig {
    fn default() -> Self {
        Self {
            weights: ClearWeights::default(),
            use_height: true,
            memory_fade_s: Some(60.0),
        }
    }
}

/// What one frame of the cost map needs.
#[derive(Clone, Copy, Debug)]
pub struct FrameInput<'a> {
    /// This frame's lidar slices (on the footprints' geometry).
    pub slices: &'a Slices,
    /// This frame's tile classifications, one a tile, or `None` when the camera gave none; then
    /// only the class memory clears the map. Pass them only on the frame whose image they were
    /// computed from: the memory carries them, at the odom cells they were seen at, to the
    /// frames in between, whereas handing stale tiles to a later frame would project an old
    /// image onto the cells the camera sees now. It also saves the memory's writes, most of the
    /// cost of a frame, on frames without a classification.
    pub tiles: Option<&'a [TileClassification]>,
    /// The robot's pose in odom.
    pub pose: Pose2<Odom>,
    /// Time, s (for the memory's fading).
    pub time: f64,
    /// Unsafe spots in odom.
    pub unsafe_spots: &'a [UnsafeSpot],
}

/// Counts of one frame of `C_VA`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CostmapStats {
    /// Cells with `C_low > 0`.
    pub obstacle_cells: usize,
    /// Obstacle cells cleared by a tile seen this frame.
    pub classified_now: usize,
    /// Obstacle cells cleared by the class memory.
    pub from_memory: usize,
    /// Obstacle cells that keep `C_low` (never classified, or faded).
    pub unclassified: usize,
    /// Cells set to `INFINITY` by unsafe spots.
    pub unsafe_cells: usize,
}

/// Cell centres a tile sees only at the body height, with the tile (if any) that sees their
/// ground point.
type AboveGroup = (Option<usize>, Vec<[f64; 2]>);

/// Builds the vegetation-aware cost map frame by frame, reusing its buffers.
#[derive(Clone, Debug)]
pub struct VegetationCostmap {
    config: VegetationConfig,
    footprints: TileFootprints,
    /// Cell centres (egocentric, m) of each footprint's cells, in the order of its indices.
    centres: Vec<Vec<[f64; 2]>>,
    /// Per tile, the cell centres it sees only at the body height, grouped by the tile (if
    /// any) that sees their ground point.
    above: Vec<Vec<AboveGroup>>,
    memory: Option<ClassMemory>,
    crit: Grid<f32>,
    va: Grid<f32>,
    heights: Vec<f32>,
    factors: Vec<f32>,
    sums: Vec<(f64, u32)>,
    regions: Vec<TileRegion>,
    regions_current: bool,
    occupied: Vec<u32>,
    /// The obstacle cells of the last frame that neither a tile nor the memory classified.
    unclassified: Vec<u32>,
    stats: CostmapStats,
}

impl VegetationCostmap {
    /// A cost-map builder over `footprints` (which fix the camera, the tile grid and the grid
    /// geometry).
    ///
    /// # Errors
    /// [`CostmapError::InvalidConfig`] for a `memory_fade_s` that is not finite and positive, or
    /// a grid whose diagonal exceeds the class memory's 4094 cells (with the memory on).
    ///
    /// # Examples
    /// ```
    /// use vern_core::*;
    /// use vern_costmap::*;
    /// let geometry = GridGeometry::centered(200, 200, 0.05)?;
    /// let footprints = TileFootprints::compute(&Camera::default(), TileGrid::QUADRANTS, &geometry)?;
    /// let mut costmap = VegetationCostmap::new(VegetationConfig::default(), footprints)?;
    /// let mut slicer = LidarSlicer::new(SliceConfig::default(), geometry, &vern_core::Body::spot())?;
    /// let mut slices = Slices::new(geometry);
    /// // Tall grass 3 m ahead, seen by the top tiles as dense grass with confidence 0.9.
    /// slicer.slice(&[[3.0, 0.2, 0.3], [3.0, 0.2, 0.7]], &mut slices)?;
    /// let tiles = [TileClassification::new(VegetationClass::DenseGrass, 0.1, 0.9)?; 4];
    /// let c_va = costmap.update(&FrameInput {
    ///     slices: &slices, tiles: Some(&tiles), pose: Pose2::default(), time: 0.0, unsafe_spots: &[],
    /// })?;
    /// let cost = *c_va.value_at(nalgebra::Point2::new(3.0, 0.2)).unwrap();
    /// assert!(cost > 0.0 && cost < ClearWeights::default().lethal_threshold());
    /// # Ok::<(), vern_costmap::CostmapError>(())
    /// ```
    pub fn new(config: VegetationConfig, footprints: TileFootprints) -> Result<Self> {
        let geometry = *footprints.geometry();
        let memory = match config.memory_fade_s {
            Some(fade) => {
                positive("memory_fade_s", fade)?;
                // An odom-aligned window that holds the egocentric grid at any heading.
                let side = ((geometry.width().max(geometry.height()) as f64)
                    * core::f64::consts::SQRT_2)
                    .ceil() as usize
                    + 2;
                Some(ClassMemory::new(geometry.resolution(), side, fade)?)
            }
            None => None,
        };
        let n_tiles = footprints.tiles().len();
        let FootprintCells {
            centres,
            above,
            regions,
        } = footprint_cells(&footprints);
        Ok(Self {
            config,
            centres,
            above,
            memory,
            crit: Grid::new(geometry, 0.0),
            va: Grid::new(geometry, 0.0),
            heights: vec![0.0; n_tiles],
            factors: vec![1.0; n_tiles],
            sums: vec![(0.0, 0); n_tiles],
            regions,
            regions_current: false,
            occupied: Vec::with_capacity(geometry.len()),
            unclassified: Vec::new(),
            stats: CostmapStats::default(),
            footprints,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VegetationConfig {
        &self.config
    }

    /// The tile footprints.
    pub fn footprints(&self) -> &TileFootprints {
        &self.footprints
    }

    /// Replaces the tile footprints (the camera's intrinsics or mount changed), keeping the
    /// class memory, which is in odom and does not depend on the camera. The next update
    /// judges its tiles by the new footprints.
    ///
    /// # Errors
    /// [`CostmapError::GeometryMismatch`] when `footprints` are on another grid or cut the
    /// image into another number of tiles: either would change the layers' sizes.
    pub fn set_footprints(&mut self, footprints: TileFootprints) -> Result<()> {
        let describe =
            |f: &TileFootprints| format!("{} tiles on {}", f.tiles().len(), f.geometry());
        if self.footprints.geometry() != footprints.geometry()
            || self.footprints.tiles().len() != footprints.tiles().len()
        {
            return Err(CostmapError::GeometryMismatch {
                expected: describe(&self.footprints),
                got: describe(&footprints),
            });
        }
        let cells = footprint_cells(&footprints);
        (self.centres, self.above, self.regions) = (cells.centres, cells.above, cells.regions);
        self.regions_current = false;
        self.footprints = footprints;
        Ok(())
    }

    /// The class memory, `None` when turned off.
    pub fn memory(&self) -> Option<&ClassMemory> {
        self.memory.as_ref()
    }

    /// Forgets the class memory (after a relocalisation, say).
    pub fn clear_memory(&mut self) {
        if let Some(m) = &mut self.memory {
            m.clear();
        }
    }

    /// `C_VA` of the last frame.
    pub fn costmap(&self) -> &Grid<f32> {
        &self.va
    }

    /// `C_VA` of the last frame, mutable, for a layer drawn over it after
    /// [`VegetationCostmap::update`] (such as [`HiddenGround`](crate::HiddenGround)); the next
    /// update rebuilds it.
    pub fn costmap_mut(&mut self) -> &mut Grid<f32> {
        &mut self.va
    }

    /// [`VegetationCostmap::costmap_mut`] with [`VegetationCostmap::unclassified`], for a layer
    /// such as [`HiddenGround`](crate::HiddenGround) that needs both.
    pub fn costmap_mut_and_unclassified(&mut self) -> (&mut Grid<f32>, &[u32]) {
        (&mut self.va, &self.unclassified)
    }

    /// `C_crit` of the last frame.
    pub fn crit(&self) -> &Grid<f32> {
        &self.crit
    }

    /// Draws more unsafe spots (odom) into this frame's `C_VA` as `INFINITY`, as
    /// [`FrameInput::unsafe_spots`] are, for a robot at `pose`, and returns how many cells
    /// turned lethal; a caller that needs the map without them copies it first.
    pub fn draw_unsafe_spots(&mut self, pose: Pose2<Odom>, spots: &[UnsafeSpot]) -> usize {
        let n = draw_unsafe_spots(&mut self.va, pose, spots);
        self.stats.unsafe_cells += n;
        n
    }

    /// The tiles' heights `h_i` of the last frame (0 when `use_height` is off).
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }

    /// The tiles' regions of the last frame, for cautious navigation; empty when the last frame
    /// had no classifications.
    pub fn regions(&self) -> &[TileRegion] {
        if self.regions_current {
            &self.regions
        } else {
            &[]
        }
    }

    /// The obstacle cells of the last frame that neither a tile nor the class memory
    /// classified, whose `C_low` `C_VA` keeps, in ascending row-major order.
    pub fn unclassified(&self) -> &[u32] {
        &self.unclassified
    }

    /// Counts of the last frame.
    pub fn stats(&self) -> CostmapStats {
        self.stats
    }

    /// The lethal threshold of `C_VA` derived from the weights.
    pub fn lethal_threshold(&self) -> f32 {
        self.config.weights.lethal_threshold()
    }

    /// Builds `C_VA` for one frame and returns it.
    ///
    /// # Errors
    /// [`CostmapError::GeometryMismatch`] when the slices are not on the footprints' geometry;
    /// [`CostmapError::TileCount`] when the classifications do not match the tile grid;
    /// [`CostmapError::InvalidConfig`] for a non-finite pose or time.
    pub fn update(&mut self, input: &FrameInput<'_>) -> Result<&Grid<f32>> {
        let geometry = *self.footprints.geometry();
        if *input.slices.geometry() != geometry {
            return Err(CostmapError::GeometryMismatch {
                expected: geometry.to_string(),
                got: input.slices.geometry().to_string(),
            });
        }
        if let Some(t) = input.tiles
            && t.len() != self.footprints.tiles().len()
        {
            return Err(CostmapError::TileCount {
                expected: self.footprints.tiles().len(),
                got: t.len(),
            });
        }
        if !input.pose.is_finite() {
            return Err(CostmapError::from(vern_core::ConfigViolation::new(
                "pose",
                f64::NAN,
                "robot pose must be finite",
            )));
        }
        crate::error::finite("time", input.time)?;
        input.slices.crit_into(&mut self.crit)?;
        let low = input.slices.low.data();
        let crit = self.crit.data();

        // Obstacle cells, and per tile the sum of C_crit over them.
        collect_obstacles(low, &mut self.occupied);
        self.sums.fill((0.0, 0));
        for &i in &self.occupied {
            let (own, above) = (
                self.footprints.tile_of_index(i as usize),
                self.footprints.tile_above_index(i as usize),
            );
            for t in own.into_iter().chain(above) {
                let s = &mut self.sums[t];
                s.0 += crit[i as usize] as f64;
                s.1 += 1;
            }
        }
        let weights = self.config.weights;
        for (t, &(sum, n)) in self.sums.iter().enumerate() {
            self.heights[t] = if self.config.use_height {
                height_of_mean(sum, n)
            } else {
                0.0
            };
            if let Some(tiles) = input.tiles {
                let c = tiles[t];
                self.factors[t] = weights.factor(c.class, c.kappa, self.heights[t]);
                let r = &mut self.regions[t];
                r.class = c.class;
                r.kappa = c.kappa;
                r.cost = self.factors[t] * 100.0;
            }
        }
        self.regions_current = input.tiles.is_some();

        // Memory: what the tiles see now is remembered at its odom position.
        let (px, py, (sin, cos)) = (input.pose.x, input.pose.y, input.pose.yaw.sin_cos());
        if let (Some(memory), Some(tiles)) = (&mut self.memory, input.tiles) {
            let seen = memory.relative(input.time);
            for (t, centres) in self.centres.iter().enumerate() {
                let c = tiles[t];
                let kappa = quantise(c.kappa, 1.0);
                let h = quantise(self.heights[t], MEMORY_HEIGHT_MAX);
                memory.record_many((px, py), (sin, cos), centres, c.class, kappa, h, seen);
            }
            // Then what a tile sees above cells whose ground point a cheaper tile (or none)
            // sees: the costlier verdict is the one remembered.
            for (t, groups) in self.above.iter().enumerate() {
                let c = tiles[t];
                let kappa = quantise(c.kappa, 1.0);
                let h = quantise(self.heights[t], MEMORY_HEIGHT_MAX);
                for (own, centres) in groups {
                    if own.is_none_or(|o| self.factors[t] > self.factors[o]) {
                        memory.record_many((px, py), (sin, cos), centres, c.class, kappa, h, seen);
                    }
                }
            }
        }

        // C_VA: C_low scaled by the tile's clear() factor, the remembered one, or kept.
        let mut stats = CostmapStats {
            obstacle_cells: self.occupied.len(),
            ..CostmapStats::default()
        };
        self.unclassified.clear();
        let va = self.va.data_mut();
        va.copy_from_slice(low);
        let use_height = self.config.use_height;
        for &i in &self.occupied {
            let i = i as usize;
            let current = input.tiles.and_then(|_| {
                let own = self.footprints.tile_of_index(i).map(|t| self.factors[t]);
                let above = self.footprints.tile_above_index(i).map(|t| self.factors[t]);
                match (own, above) {
                    (Some(a), Some(b)) => Some(a.max(b)),
                    (a, b) => a.or(b),
                }
            });
            let factor = match current {
                Some(f) => {
                    stats.classified_now += 1;
                    f
                }
                None => {
                    let remembered = self.memory.as_ref().and_then(|m| {
                        let (col, row) =
                            ((i % geometry.width()) as f64, (i / geometry.width()) as f64);
                        let x = geometry.origin().x + (col + 0.5) * geometry.resolution();
                        let y = geometry.origin().y + (row + 0.5) * geometry.resolution();
                        m.lookup_xy(px + cos * x - sin * y, py + sin * x + cos * y, input.time)
                    });
                    match remembered {
                        Some(r) => {
                            stats.from_memory += 1;
                            weights.factor(
                                r.class,
                                r.kappa,
                                if use_height { r.height } else { 0.0 },
                            )
                        }
                        None => {
                            stats.unclassified += 1;
                            self.unclassified.push(i as u32);
                            1.0
                        }
                    }
                }
            };
            va[i] = low[i] * factor;
        }

        stats.unsafe_cells = draw_unsafe_spots(&mut self.va, input.pose, input.unsafe_spots);
        self.stats = stats;
        Ok(&self.va)
    }
}

/// Per tile of `footprints`: its cells' centres, the cells it sees only at the body height
/// grouped by the tile that sees their ground, and its region (filled by each update).
fn footprint_cells(footprints: &TileFootprints) -> FootprintCells {
    let geometry = *footprints.geometry();
    let n_tiles = footprints.tiles().len();
    let centres = (0..n_tiles)
        .map(|t| {
            footprints
                .cells(t)
                .filter_map(|c| geometry.cell_center(c))
                .map(|p| [p.x, p.y])
                .collect()
        })
        .collect();
    let above = (0..n_tiles)
        .map(|t| {
            let mut groups: Vec<AboveGroup> = Vec::new();
            for &i in footprints.above_indices(t) {
                let own = footprints.tile_of_index(i as usize);
                let Some(p) = geometry
                    .cell(i as usize)
                    .and_then(|c| geometry.cell_center(c))
                else {
                    continue;
                };
                match groups.iter_mut().find(|(o, _)| *o == own) {
                    Some((_, g)) => g.push([p.x, p.y]),
                    None => groups.push((own, vec![[p.x, p.y]])),
                }
            }
            groups
        })
        .collect();
    let regions = (0..n_tiles)
        .map(|t| TileRegion {
            tile: t,
            class: vern_core::VegetationClass::Tree,
            cost: 100.0,
            kappa: 0.0,
            cells: footprints.cells(t).collect(),
        })
        .collect();
    FootprintCells {
        centres,
        above,
        regions,
    }
}

/// What [`VegetationCostmap`] derives from its footprints, per tile.
struct FootprintCells {
    centres: Vec<Vec<[f64; 2]>>,
    above: Vec<Vec<AboveGroup>>,
    regions: Vec<TileRegion>,
}

/// Draws `spots` (odom) as lethal discs (`INFINITY`, at least half a cell wide) into the
/// egocentric `grid` of a robot at `pose`, and returns how many cells turned lethal. Spots with
/// a non-finite centre or a NaN or negative radius are skipped; a non-finite pose draws nothing.
///
/// # Examples
/// ```
/// use vern_core::*;
/// use vern_costmap::{UnsafeSpot, draw_unsafe_spots};
/// let mut grid = Grid::new(GridGeometry::centered(100, 100, 0.05)?, 0.0f32);
/// let spots = [UnsafeSpot { at: Point2::new(2.0, 1.0), radius: 0.3 }];
/// // The robot at (1, 1) facing +y: the spot is 1 m to its right.
/// let n = draw_unsafe_spots(&mut grid, Pose2::new(1.0, 1.0, core::f64::consts::FRAC_PI_2), &spots);
/// assert!(n > 100);
/// assert!(grid.value_at(nalgebra::Point2::new(0.0, -1.0)).is_some_and(|v| v.is_infinite()));
/// # Ok::<(), vern_core::Error>(())
/// ```
pub fn draw_unsafe_spots(grid: &mut Grid<f32>, pose: Pose2<Odom>, spots: &[UnsafeSpot]) -> usize {
    if !pose.is_finite() {
        return 0;
    }
    let to_c = pose.frame_to_costmap();
    let min_r = 0.5 * grid.resolution();
    let mut n = 0;
    for spot in spots {
        if !spot.at.is_finite() || spot.radius.is_nan() || spot.radius < 0.0 {
            continue;
        }
        let c = to_c.apply(spot.at);
        grid.for_each_in_disc(c.coords(), spot.radius.max(min_r), |_, v| {
            if *v != f32::INFINITY {
                n += 1;
                *v = f32::INFINITY;
            }
        });
    }
    n
}

/// The row-major indices of the cells with a positive value, into `out` (cleared first). Chunks
/// of 16 cells are tested at once, since most of a cost map is free.
fn collect_obstacles(low: &[f32], out: &mut Vec<u32>) {
    out.clear();
    let mut base = 0u32;
    let mut chunks = low.chunks_exact(16);
    for chunk in &mut chunks {
        // Any set bit other than the sign: a non-zero value.
        if chunk
            .iter()
            .fold(0u32, |a, v| a | (v.to_bits() & 0x7fff_ffff))
            != 0
        {
            for (k, v) in chunk.iter().enumerate() {
                if *v > 0.0 {
                    out.push(base + k as u32);
                }
            }
        }
        base += 16;
    }
    for (k, v) in chunks.remainder().iter().enumerate() {
        if *v > 0.0 {
            out.push(base + k as u32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacles_collected_in_every_chunk_position() {
        let mut low = vec![0.0f32; 37];
        for i in [0, 15, 16, 17, 31, 32, 36] {
            low[i] = 100.0;
        }
        low[5] = -0.0;
        low[6] = -3.0;
        let mut out = Vec::new();
        collect_obstacles(&low, &mut out);
        assert_eq!(out, vec![0, 15, 16, 17, 31, 32, 36]);
    }
}
