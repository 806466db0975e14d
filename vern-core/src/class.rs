//! The four vegetation classes of the VERN paper and their pliability.

use core::fmt;
use core::str::FromStr;

/// A vegetation class, `j` in the paper: 1 sparse grass, 2 dense grass (pliable, PV),
/// 3 bush, 4 tree (non-pliable, NPV).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum VegetationClass {
    /// Sparse tall grass: pliable.
    SparseGrass,
    /// Dense tall grass: pliable, but slows and can entrap the robot.
    DenseGrass,
    /// A bush or shrub (0.1 to 0.5 m): non-pliable.
    Bush,
    /// A tree (taller than 2 m): non-pliable.
    Tree,
}

impl VegetationClass {
    /// Every class, in the paper's order (j = 1..4).
    pub const ALL: [VegetationClass; 4] = [
        VegetationClass::SparseGrass,
        VegetationClass::DenseGrass,
        VegetationClass::Bush,
        VegetationClass::Tree,
    ];

    /// Number of classes.
    pub const COUNT: usize = 4;

    /// `true` for grass (pliable vegetation, PV), which the robot may push through.
    ///
    /// # Examples
    /// ```
    /// use vern_core::VegetationClass;
    /// assert!(VegetationClass::DenseGrass.is_pliable());
    /// assert!(!VegetationClass::Bush.is_pliable());
    /// ```
    pub const fn is_pliable(self) -> bool {
        matches!(
            self,
            VegetationClass::SparseGrass | VegetationClass::DenseGrass
        )
    }

    /// Zero-based index, `j - 1` in the paper.
    pub const fn index(self) -> usize {
        match self {
            VegetationClass::SparseGrass => 0,
            VegetationClass::DenseGrass => 1,
            VegetationClass::Bush => 2,
            VegetationClass::Tree => 3,
        }
    }

    /// The class with zero-based index `i`, or `None` when `i >= 4`.
    pub const fn from_index(i: usize) -> Option<Self> {
        match i {
            0 => Some(VegetationClass::SparseGrass),
            1 => Some(VegetationClass::DenseGrass),
            2 => Some(VegetationClass::Bush),
            3 => Some(VegetationClass::Tree),
            _ => None,
        }
    }

    /// The snake_case name, also the folder name of the class in a dataset
    /// (`sparse_grass`, `dense_grass`, `bush`, `tree`).
    pub const fn name(self) -> &'static str {
        match self {
            VegetationClass::SparseGrass => "sparse_grass",
            VegetationClass::DenseGrass => "dense_grass",
            VegetationClass::Bush => "bush",
            VegetationClass::Tree => "tree",
        }
    }
}

impl fmt::Display for VegetationClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a [`VegetationClass`] from text.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown vegetation class {0:?} (expected sparse_grass, dense_grass, bush or tree)")]
pub struct ParseClassError(pub String);

impl FromStr for VegetationClass {
    type Err = ParseClassError;

    /// Parses the snake_case name.
    ///
    /// ```
    /// let c: vern_core::VegetationClass = "tree".parse().unwrap();
    /// assert_eq!(c, vern_core::VegetationClass::Tree);
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        VegetationClass::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| ParseClassError(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trip_and_names() {
        for c in VegetationClass::ALL {
            assert_eq!(VegetationClass::from_index(c.index()), Some(c));
            assert_eq!(c.name().parse::<VegetationClass>(), Ok(c));
        }
        assert_eq!(VegetationClass::from_index(4), None);
        assert!("grass".parse::<VegetationClass>().is_err());
    }
}
