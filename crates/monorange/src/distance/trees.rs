//! A compact, dependency-free form of a boosted tree ensemble: what the learned
//! estimator needs to predict, and no more (the trainer's per-node statistics are
//! dropped, which makes model files about eight times smaller). `TreeEnsemble` is the
//! file's form; `Forest` the one predictions walk.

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
    /// Child for values below the threshold.
    pub left: Vec<u32>,
    /// Child for values at or above it.
    pub right: Vec<u32>,
    /// Where a missing (NaN) feature goes.
    pub missing: Vec<u32>,
    /// Leaf values (unused at splits).
    pub value: Vec<f32>,
}

impl CompactTree {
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
    /// Added to every prediction.
    pub base_score: f64,
    /// The trees, summed.
    pub trees: Vec<CompactTree>,
}

impl TreeEnsemble {
    /// Checks every tree's indices, and that each is a tree (every node reached once
    /// from the root), which is what `Forest` needs.
    pub fn validate(&self, n_features: usize) -> Result<(), String> {
        self.forest(n_features).map(|_| ())
    }

    /// The checked ensemble laid out for walking (see `validate`).
    pub fn forest(&self, n_features: usize) -> Result<Forest, String> {
        self.trees
            .iter()
            .enumerate()
            .try_for_each(|(k, t)| t.validate(n_features).map_err(|e| format!("tree {k}: {e}")))?;
        Forest::new(self)
    }
}

/// One node of a [`Forest`]: 16 bytes. A leaf is a node that leads to itself
/// whatever the row (threshold NaN: never at or above it; missing goes left, to
/// itself), so a walk can take a fixed number of steps with no test for leaves.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FlatNode {
    /// The split's threshold; NaN at a leaf.
    threshold: f64,
    /// The left child (the right one is next to it); a leaf's own index.
    child: u32,
    /// The split feature; 0 at a leaf, which reads it and stays.
    feature: u16,
    /// Whether a missing (NaN) feature goes right.
    missing_right: bool,
}

/// Trees walked side by side: their steps do not depend on each other, so the
/// processor overlaps them instead of waiting for each load in turn.
const LANES: usize = 8;

/// The ensemble as the estimator walks it: every tree's nodes in one array, each
/// tree breadth-first with a split's two children side by side, so a step down is
/// one compare and one add with no branch on the direction, and trees walked
/// `LANES` at a time for as many steps as the deepest of them.
#[derive(Debug, Clone, PartialEq)]
pub struct Forest {
    base_score: f64,
    nodes: Vec<FlatNode>,
    /// Leaf values by node (0 at splits).
    values: Vec<f64>,
    roots: Vec<u32>,
    /// Steps to a leaf for each group of `LANES` trees: the deepest one's.
    group_depths: Vec<u8>,
}

impl Forest {
    /// Lays out a validated ensemble; refuses one whose nodes are shared or
    /// looped, whose missing branch is a third child, or deeper than 255.
    pub fn new(ensemble: &TreeEnsemble) -> Result<Forest, String> {
        let too_many = |_| "too many nodes".to_string();
        let mut nodes = Vec::new();
        let mut values = Vec::new();
        let mut roots = Vec::with_capacity(ensemble.trees.len());
        let mut depths = Vec::with_capacity(ensemble.trees.len());
        for (k, tree) in ensemble.trees.iter().enumerate() {
            let first = nodes.len();
            roots.push(u32::try_from(first).map_err(too_many)?);
            // (node in the compact tree, its slot here, its depth), breadth first.
            let mut queue = std::collections::VecDeque::from([(0usize, first, 0usize)]);
            nodes.push(FlatNode::leaf_at(first).map_err(too_many)?);
            values.push(0.0);
            let mut depth = 0;
            while let Some((from, slot, level)) = queue.pop_front() {
                if nodes.len() - first > tree.feature.len() {
                    return Err(format!("tree {k}: a node is reached twice (not a tree)"));
                }
                let at = |v: &[u32]| v.get(from).map(|&c| c as usize);
                let feature = tree.feature.get(from).copied().unwrap_or(LEAF);
                if feature == LEAF {
                    values[slot] = f64::from(tree.value.get(from).copied().unwrap_or(0.0));
                    depth = depth.max(level);
                    continue;
                }
                let (Some(left), Some(right), Some(missing)) = (at(&tree.left), at(&tree.right), at(&tree.missing))
                else {
                    return Err(format!("tree {k}: node {from} has no children"));
                };
                if missing != left && missing != right {
                    return Err(format!("tree {k}: node {from} sends missing values to a third child"));
                }
                let child = nodes.len();
                nodes[slot] = FlatNode {
                    threshold: tree.threshold.get(from).copied().unwrap_or(f64::NAN),
                    child: u32::try_from(child).map_err(too_many)?,
                    feature,
                    missing_right: missing == right && missing != left,
                };
                nodes.extend([
                    FlatNode::leaf_at(child).map_err(too_many)?,
                    FlatNode::leaf_at(child + 1).map_err(too_many)?,
                ]);
                values.extend([0.0, 0.0]);
                queue.extend([(left, child, level + 1), (right, child + 1, level + 1)]);
            }
            depths.push(u8::try_from(depth).map_err(|_| format!("tree {k} is deeper than 255"))?);
        }
        Ok(Forest {
            base_score: ensemble.base_score,
            nodes,
            values,
            roots,
            group_depths: depths
                .chunks(LANES)
                .map(|g| g.iter().copied().max().unwrap_or(0))
                .collect(),
        })
    }

    /// The base score plus every tree's leaf for a row. Features past the row's end
    /// read as missing.
    pub fn predict(&self, row: &[f64]) -> f64 {
        let mut sum = self.base_score;
        for (roots, &depth) in self.roots.chunks(LANES).zip(&self.group_depths) {
            let mut at = [0u32; LANES];
            at[..roots.len()].copy_from_slice(roots);
            let at = &mut at[..roots.len()];
            for _ in 0..depth {
                for i in at.iter_mut() {
                    let node = self.nodes[*i as usize];
                    let v = row.get(node.feature as usize).copied().unwrap_or(f64::NAN);
                    let right = (v >= node.threshold) | (v.is_nan() & node.missing_right);
                    *i = node.child + right as u32;
                }
            }
            sum += at.iter().map(|&i| self.values[i as usize]).sum::<f64>();
        }
        sum
    }
}

impl FlatNode {
    fn leaf_at(index: usize) -> Result<FlatNode, std::num::TryFromIntError> {
        Ok(FlatNode {
            threshold: f64::NAN,
            child: u32::try_from(index)?,
            feature: 0,
            missing_right: false,
        })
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
        let forest = Forest::new(&e).unwrap();
        assert_eq!(forest.predict(&[1.0]), 8.0);
        assert_eq!(forest.predict(&[2.0]), 12.0);
        assert_eq!(forest.predict(&[f64::NAN]), 12.0);
        assert_eq!((forest.roots.len(), forest.nodes.len()), (2, 6));
        assert!(e.validate(1).is_ok());
        let mut bad = stump();
        bad.left[0] = 9;
        assert!(bad.validate(1).is_err());
        assert!(stump().validate(0).is_err());
    }

    #[test]
    fn refuses_what_is_not_a_tree() {
        let one = |t: CompactTree| TreeEnsemble {
            base_score: 0.0,
            trees: vec![t],
        };
        // A split whose child is the root: a loop.
        let mut looped = stump();
        looped.left[0] = 0;
        assert!(one(looped).validate(1).unwrap_err().contains("reached twice"));
        // Missing values sent to a node that is neither child.
        let mut third = stump();
        third.feature.push(LEAF);
        for v in [&mut third.left, &mut third.right, &mut third.missing] {
            v.push(0);
        }
        third.threshold.push(0.0);
        third.value.push(5.0);
        third.missing[0] = 3;
        assert!(one(third).validate(1).unwrap_err().contains("third child"));
    }

    #[test]
    fn deeper_trees_walk_to_the_right_leaf() {
        // x0 < 0 ? (x1 < 0 ? 1 : 2) : 3, with node numbers not in breadth-first order.
        let t = CompactTree {
            feature: vec![0, LEAF, 1, LEAF, LEAF],
            threshold: vec![0.0, 0.0, 0.0, 0.0, 0.0],
            left: vec![2, 0, 3, 0, 0],
            right: vec![1, 0, 4, 0, 0],
            missing: vec![2, 0, 4, 0, 0],
            value: vec![0.0, 3.0, 0.0, 1.0, 2.0],
        };
        let e = TreeEnsemble {
            base_score: 0.0,
            trees: vec![t],
        };
        e.validate(2).unwrap();
        let f = Forest::new(&e).unwrap();
        assert_eq!(f.predict(&[-1.0, -1.0]), 1.0);
        assert_eq!(f.predict(&[-1.0, 1.0]), 2.0);
        assert_eq!(f.predict(&[1.0, -1.0]), 3.0);
        assert_eq!(f.predict(&[f64::NAN, f64::NAN]), 2.0);
        assert_eq!(f.predict(&[-1.0]), 2.0, "a short row reads as missing");
    }
}
