//! Accuracy, macro F-score and the confusion matrix of a four-class prediction.

use core::fmt;

use vern_core::VegetationClass;

/// One class's scores on a labelled set.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ClassScores {
    /// Of the tiles predicted as the class, the share that are (1 when none is predicted).
    pub precision: f64,
    /// Of the tiles of the class, the share predicted as it (1 when there is none).
    pub recall: f64,
    /// The harmonic mean of the two, as [`Metrics::macro_f1`] averages it.
    pub f1: f64,
    /// Tiles of the class.
    pub support: usize,
}

/// Classification quality on a labelled set.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Correct predictions over all.
    pub accuracy: f64,
    /// The mean over the four classes of each class's F1 (a class never predicted nor
    /// present counts as 1).
    pub macro_f1: f64,
    /// `confusion[true][predicted]`, class indices in the paper's order.
    pub confusion: [[usize; VegetationClass::COUNT]; VegetationClass::COUNT],
}

impl Metrics {
    /// The metrics of `(truth, prediction)` pairs.
    ///
    /// # Examples
    /// ```
    /// use vern_core::VegetationClass::*;
    /// let m = vern_classify::Metrics::from_pairs([(Bush, Bush), (Tree, Tree), (Tree, Bush), (SparseGrass, SparseGrass)]);
    /// assert_eq!(m.accuracy, 0.75);
    /// assert_eq!(m.confusion[3][2], 1);
    /// ```
    pub fn from_pairs(pairs: impl IntoIterator<Item = (VegetationClass, VegetationClass)>) -> Self {
        let mut confusion = [[0usize; 4]; 4];
        for (t, p) in pairs {
            confusion[t.index()][p.index()] += 1;
        }
        Self::from_confusion(confusion)
    }

    /// Each class's precision, recall, F1 and support, in [`VegetationClass::index`] order.
    ///
    /// # Examples
    /// ```
    /// use vern_core::VegetationClass::*;
    /// let m = vern_classify::Metrics::from_pairs([(Bush, Bush), (Tree, Bush), (Tree, Tree)]);
    /// let bush = m.per_class()[Bush.index()];
    /// assert_eq!((bush.precision, bush.recall, bush.support), (0.5, 1.0, 1));
    /// let tree = m.per_class()[Tree.index()];
    /// assert_eq!((tree.precision, tree.recall, tree.support), (1.0, 0.5, 2));
    /// ```
    pub fn per_class(&self) -> [ClassScores; VegetationClass::COUNT] {
        let c = &self.confusion;
        core::array::from_fn(|k| {
            let tp = c[k][k] as f64;
            let predicted: usize = (0..VegetationClass::COUNT).map(|t| c[t][k]).sum();
            let support: usize = c[k].iter().sum();
            let share = |n: usize| if n == 0 { 1.0 } else { tp / n as f64 };
            let (precision, recall) = (share(predicted), share(support));
            let f1 = if predicted + support == 0 {
                1.0
            } else {
                2.0 * tp / (predicted + support) as f64
            };
            ClassScores {
                precision,
                recall,
                f1,
                support,
            }
        })
    }

    /// The metrics of a confusion matrix, `confusion[true][predicted]` (summed over several
    /// runs, for example).
    ///
    /// # Examples
    /// ```
    /// let mut c = [[0; 4]; 4];
    /// c[0][0] = 3;
    /// c[2][0] = 1;
    /// let m = vern_classify::Metrics::from_confusion(c);
    /// assert_eq!(m.accuracy, 0.75);
    /// ```
    pub fn from_confusion(
        confusion: [[usize; VegetationClass::COUNT]; VegetationClass::COUNT],
    ) -> Self {
        let n: usize = confusion.iter().flatten().sum();
        let correct: usize = (0..4).map(|i| confusion[i][i]).sum();
        let f1 = |c: usize| {
            let tp = confusion[c][c] as f64;
            let fp: f64 = (0..4)
                .filter(|&t| t != c)
                .map(|t| confusion[t][c] as f64)
                .sum();
            let fneg: f64 = (0..4)
                .filter(|&p| p != c)
                .map(|p| confusion[c][p] as f64)
                .sum();
            if tp + fp + fneg == 0.0 {
                1.0
            } else {
                2.0 * tp / (2.0 * tp + fp + fneg)
            }
        };
        Self {
            accuracy: if n == 0 {
                0.0
            } else {
                correct as f64 / n as f64
            },
            macro_f1: (0..4).map(f1).sum::<f64>() / 4.0,
            confusion,
        }
    }
}

impl fmt::Display for Metrics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "accuracy {:.3}, macro F1 {:.3}",
            self.accuracy, self.macro_f1
        )?;
        writeln!(
            f,
            "| true \\ predicted | sparse_grass | dense_grass | bush | tree |"
        )?;
        writeln!(f, "| --- | --- | --- | --- | --- |")?;
        for c in VegetationClass::ALL {
            let row = self.confusion[c.index()];
            writeln!(
                f,
                "| {} | {} | {} | {} | {} |",
                c.name(),
                row[0],
                row[1],
                row[2],
                row[3]
            )?;
        }
        Ok(())
    }
}
