//! A compact, dependency-free form of a boosted tree ensemble: what the learned
//! estimator needs to predict, and no more (the trainer's per-node statistics are
//! dropped, which makes model files about eight times smaller).

use serde::{Deserialize, Serialize};

/// Marks a leaf in `CompactTree::feature`.
pub const LEAF: u16 = u16::MAX;

/// One regression tree as parallel arrays indexed by node; node 0 is the root.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompactTree {
    /// Split feature, or `LEAF`.
    pub feature: Vec<u16>,
    /// Go left when the feature is below this value.
    pub threshold: Vec<f64>,
    pub left: Vec<u32>,
    pub right: Vec<u32>,
    /// Where a missing (NaN) feature goes.
    pub missing: Vec<u32>,
    /// Leaf values (unused at splits).
    pub value: Vec<f32>,
}

impl CompactTree {
    fn predict(&self, row: &[f64]) -> f64 {
        let mut i = 0usize;
        // A well-formed tree ends in a leaf within its node count; the bound keeps a
        // corrupt file from looping.
        for _ in 0..=self.feature.len() {
            let f = self.feature.get(i).copied().unwrap_or(LEAF);
            if f == LEAF {
                return self.value.get(i).copied().unwrap_or(0.0) as f64;
            }
            let v = row.get(f as usize).copied().unwrap_or(f64::NAN);
            // `get` throughout: a tree that was never validated must not panic.
            let next = if v.is_nan() {
                self.missing.get(i)
            } else if v < self.threshold.get(i).copied().unwrap_or(f64::NAN) {
                self.left.get(i)
            } else {
                self.right.get(i)
            };
            let Some(&next) = next else { return 0.0 };
            i = next as usize;
        }
        0.0
    }

    /// Checks that every index is in range and the arrays agree in length.
    pub fn validate(&self, n_features: usize) -> Result<(), String> {
        let n = self.feature.len();
        let lens = [
            self.threshold.len(),
            self.left.len(),
            self.right.len(),
            self.missing.len(),
            self.value.len(),
        ];
        if n == 0 || lens.iter().any(|&l| l != n) {
            return Err("tree arrays are empty or of different lengths".into());
        }
        for i in 0..n {
            if self.feature[i] == LEAF {
                continue;
            }
            if self.feature[i] as usize >= n_features {
                return Err(format!(
                    "node {i} splits on feature {} of {n_features}",
                    self.feature[i]
                ));
            }
            if [self.left[i], self.right[i], self.missing[i]]
                .iter()
                .any(|&c| c as usize >= n)
            {
                return Err(format!("node {i} points past the tree's {n} nodes"));
            }
        }
        Ok(())
    }
}

/// Sum of trees plus a base score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TreeEnsemble {
    pub base_score: f64,
    pub trees: Vec<CompactTree>,
}

impl TreeEnsemble {
    pub fn predict(&self, row: &[f64]) -> f64 {
        self.base_score + self.trees.iter().map(|t| t.predict(row)).sum::<f64>()
    }

    pub fn validate(&self, n_features: usize) -> Result<(), String> {
        self.trees
            .iter()
            .enumerate()
            .try_for_each(|(k, t)| t.validate(n_features).map_err(|e| format!("tree {k}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stump() -> CompactTree {
        CompactTree {
            feature: vec![0, LEAF, LEAF],
            threshold: vec![1.5, 0.0, 0.0],
            left: vec![1, 0, 0],
            right: vec![2, 0, 0],
            missing: vec![2, 0, 0],
            value: vec![0.0, -1.0, 1.0],
        }
    }

    #[test]
    fn predicts_through_splits_and_missing_values() {
        let e = TreeEnsemble {
            base_score: 10.0,
            trees: vec![stump(), stump()],
        };
        assert_eq!(e.predict(&[1.0]), 8.0);
        assert_eq!(e.predict(&[2.0]), 12.0);
        assert_eq!(e.predict(&[f64::NAN]), 12.0);
        assert!(e.validate(1).is_ok());
        let mut bad = stump();
        bad.left[0] = 9;
        assert!(bad.validate(1).is_err());
        assert!(stump().validate(0).is_err());
        // Unvalidated and broken: no panic, no endless walk.
        let mut short = stump();
        short.right.clear();
        short.left[0] = 0;
        assert_eq!(short.predict(&[2.0]), 0.0);
        assert_eq!(short.predict(&[1.0]), 0.0);
    }
}
