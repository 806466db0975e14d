//! The error type of vern-costmap.

/// Everything that can go wrong while building a cost map.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CostmapError {
    /// A vern-core type rejected its input (grid geometry, tile grid, ranges).
    #[error(transparent)]
    Core(#[from] vern_core::Error),
    /// The clear() weights break one of the paper's constraints.
    #[error(
        "clear() weights break {constraint}: w_s = {w_s}, w_d = {w_d}, w_npv = {w_npv}, b_npv = {b_npv}"
    )]
    InvalidWeights {
        /// The constraint broken, as the paper writes it (`0 < w_s < w_d`, ...).
        constraint: &'static str,
        /// Sparse-grass weight.
        w_s: f32,
        /// Dense-grass weight.
        w_d: f32,
        /// Non-pliable weight.
        w_npv: f32,
        /// Non-pliable bias.
        b_npv: f32,
    },
    /// A configuration value is out of its valid range (NaN included).
    #[error(transparent)]
    InvalidConfig(#[from] vern_core::ConfigViolation),
    /// A PointCloud2-style buffer whose layout cannot hold its fields.
    #[error(
        "point cloud layout invalid: point_step {point_step}, x/y/z offsets {x_offset}/{y_offset}/{z_offset} (each field needs 4 bytes inside the step)"
    )]
    CloudLayout {
        /// Bytes per point.
        point_step: usize,
        /// Offset of x, bytes.
        x_offset: usize,
        /// Offset of y, bytes.
        y_offset: usize,
        /// Offset of z, bytes.
        z_offset: usize,
    },
    /// A PointCloud2-style buffer whose length is not a multiple of the point step.
    #[error("point cloud buffer of {len} bytes is not a whole number of {point_step}-byte points")]
    TruncatedCloud {
        /// Buffer length, bytes.
        len: usize,
        /// Bytes per point.
        point_step: usize,
    },
    /// A grid handed in does not match the geometry the cost map was built for.
    #[error("grid mismatch: expected {expected}, got {got}")]
    GeometryMismatch {
        /// The expected geometry.
        expected: String,
        /// The geometry received.
        got: String,
    },
    /// The number of tile classifications does not match the tile grid.
    #[error("expected {expected} tile classifications (one a tile), got {got}")]
    TileCount {
        /// Tiles in the grid.
        expected: usize,
        /// Classifications given.
        got: usize,
    },
    /// Writing a picture failed.
    #[error(transparent)]
    Image(#[from] image::ImageError),
}

/// `Result` with [`CostmapError`] as its default error.
pub type Result<T, E = CostmapError> = std::result::Result<T, E>;

impl From<CostmapError> for vern_core::Error {
    fn from(e: CostmapError) -> Self {
        match e {
            CostmapError::Core(e) => e,
            other => vern_core::Error::component(other),
        }
    }
}

/// The shared checks of vern-core, under short names; their errors convert with `?`.
pub(crate) use vern_core::{require_finite as finite, require_positive as positive};

/// A height band with finite ends and `z_max > z_min`.
pub(crate) fn valid_band(band: crate::slices::Band) -> Result<()> {
    finite("band.z_min", band.z_min as f64)?;
    finite("band.z_max", band.z_max as f64)?;
    if band.z_max <= band.z_min {
        return Err(CostmapError::from(vern_core::ConfigViolation::new(
            "band",
            band.z_max as f64,
            "z_max must exceed z_min",
        )));
    }
    Ok(())
}

/// A finite value in (0, 1].
pub(crate) fn in_unit_interval(field: &'static str, value: f64) -> Result<()> {
    if !(value > 0.0 && value <= 1.0) {
        return Err(CostmapError::from(vern_core::ConfigViolation::new(
            field,
            value,
            "must lie in (0, 1]",
        )));
    }
    Ok(())
}

/// A count of at least 2.
pub(crate) fn at_least_two(field: &'static str, n: usize) -> Result<()> {
    if n < 2 {
        return Err(CostmapError::from(vern_core::ConfigViolation::new(
            field,
            n as f64,
            "must be at least 2",
        )));
    }
    Ok(())
}

/// The azimuths of an organised cloud of `len` points in `rings` rows.
pub(crate) fn azimuths_of(len: usize, rings: usize) -> Result<usize> {
    if rings == 0 || !len.is_multiple_of(rings) {
        return Err(CostmapError::from(vern_core::ConfigViolation::new(
            "rings",
            rings as f64,
            "must divide the organised cloud's length",
        )));
    }
    Ok(len / rings)
}
