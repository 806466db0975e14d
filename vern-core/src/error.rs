//! The error type of vern-core and of the seams between the crates.

/// A boxed error from a component behind one of the seams (a classifier, a planner, ...).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Everything that can go wrong in vern-core, and the error the seam traits return.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A grid needs at least one cell.
    #[error("grid size must be non-zero, got {width} x {height} cells")]
    EmptyGrid {
        /// Requested width in cells.
        width: usize,
        /// Requested height in cells.
        height: usize,
    },
    /// A grid has more cells than [`GridGeometry::MAX_CELLS`](crate::GridGeometry::MAX_CELLS).
    #[error(
        "grid of {width} x {height} cells is too large (at most {} cells)",
        crate::GridGeometry::MAX_CELLS
    )]
    GridTooLarge {
        /// Requested width in cells.
        width: usize,
        /// Requested height in cells.
        height: usize,
    },
    /// A grid's resolution must be finite and positive.
    #[error("grid resolution must be finite and > 0 m, got {0}")]
    InvalidResolution(f64),
    /// A grid's origin must be finite.
    #[error("grid origin must be finite, got ({x}, {y})")]
    InvalidOrigin {
        /// Origin x, m.
        x: f64,
        /// Origin y, m.
        y: f64,
    },
    /// A data buffer does not match the grid it is meant for.
    #[error("grid data has {got} values, expected {expected}")]
    DataLength {
        /// Cells in the grid.
        expected: usize,
        /// Values handed in.
        got: usize,
    },
    /// Two grids that must share a geometry do not.
    #[error("grid geometries differ: {expected} vs {got}")]
    GeometryMismatch {
        /// The geometry expected, as text.
        expected: String,
        /// The geometry received, as text.
        got: String,
    },
    /// A tile grid needs at least one row and one column.
    #[error("tile grid must have at least 1 x 1 tiles, got {rows} x {cols}")]
    EmptyTileGrid {
        /// Requested rows.
        rows: usize,
        /// Requested columns.
        cols: usize,
    },
    /// A tile grid has more rows or columns than [`TileGrid::MAX_SIDE`](crate::TileGrid::MAX_SIDE).
    #[error(
        "tile grid of {rows} x {cols} tiles is too large (at most {} a side)",
        crate::TileGrid::MAX_SIDE
    )]
    TileGridTooLarge {
        /// Requested rows.
        rows: usize,
        /// Requested columns.
        cols: usize,
    },
    /// An image is smaller than the tile grid cut from it.
    #[error("image of {width} x {height} px cannot be cut into {rows} x {cols} tiles")]
    ImageTooSmall {
        /// Image width, px.
        width: u32,
        /// Image height, px.
        height: u32,
        /// Tile rows.
        rows: usize,
        /// Tile columns.
        cols: usize,
    },
    /// An RGB buffer does not match its stated size.
    #[error("image buffer has {got} bytes, expected {expected} for {width} x {height} RGB8")]
    ImageSize {
        /// Image width, px.
        width: u32,
        /// Image height, px.
        height: u32,
        /// Bytes expected (`width * height * 3`).
        expected: usize,
        /// Bytes handed in.
        got: usize,
    },
    /// A scalar lies outside the range it must lie in (NaN included).
    #[error("{field} must be in [{min}, {max}], got {value}")]
    OutOfRange {
        /// The field or argument, by name.
        field: &'static str,
        /// The value handed in.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{field} must be finite, got {value}")]
    NotFinite {
        /// The field or argument, by name.
        field: &'static str,
        /// The value handed in.
        value: f64,
    },
    /// An error of a component behind a seam (classifier, planner, recovery behaviour).
    #[error(transparent)]
    Component(BoxError),
}

impl Error {
    /// Wraps a component's own error so that it crosses a seam.
    ///
    /// # Examples
    /// ```
    /// let e = vern_core::Error::component(std::io::Error::other("camera unplugged"));
    /// assert_eq!(e.to_string(), "camera unplugged");
    /// ```
    pub fn component<E: std::error::Error + Send + Sync + 'static>(error: E) -> Self {
        Error::Component(Box::new(error))
    }
}

/// `Result` with vern-core's [`enum@Error`] as its default error.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that `value` is finite and within `[min, max]`.
pub(crate) fn check_range(field: &'static str, value: f64, min: f64, max: f64) -> Result<()> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}
