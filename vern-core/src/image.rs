//! A borrowed RGB8 image, the camera frame handed to a classifier.

use crate::error::{Error, Result};

/// A borrowed, packed, row-major RGB8 image (row 0 at the top, 3 bytes a pixel).
#[derive(Clone, Copy, Debug)]
pub struct RgbImageView<'a> {
    width: u32,
    height: u32,
    data: &'a [u8],
}

impl<'a> RgbImageView<'a> {
    /// Wraps `data` as a `width x height` RGB8 image.
    ///
    /// # Errors
    /// [`Error::ImageSize`] when `data.len() != width * height * 3` or the image is empty.
    ///
    /// # Examples
    /// ```
    /// let px = vec![0u8; 4 * 2 * 3];
    /// let img = vern_core::RgbImageView::new(4, 2, &px).unwrap();
    /// assert_eq!(img.pixel(3, 1), Some([0, 0, 0]));
    /// assert!(vern_core::RgbImageView::new(4, 3, &px).is_err());
    /// ```
    pub fn new(width: u32, height: u32, data: &'a [u8]) -> Result<Self> {
        let expected = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(3));
        match expected {
            Some(expected) if expected == data.len() && expected > 0 => Ok(Self {
                width,
                height,
                data,
            }),
            _ => Err(Error::ImageSize {
                width,
                height,
                expected: expected.unwrap_or(usize::MAX),
                got: data.len(),
            }),
        }
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The packed bytes.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// The pixel at column `u`, row `v`, or `None` outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> Option<[u8; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = (v as usize * self.width as usize + u as usize) * 3;
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }
}
