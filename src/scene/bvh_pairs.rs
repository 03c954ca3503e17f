//! A binary BVH in the form the kernels traverse: one `BvhPair` per interior node.

use super::bvh::BvhNode;
use crate::layout::{BvhPair, PAIR_LEAF};

/// The pairs of one tree (`tree[0]` its root, depth-first as `bvh::build` lays it out), numbered
/// in the same order, so the root is pair 0. A tree that is one leaf becomes one pair of that
/// leaf and an empty one.
pub fn pairs(tree: &[BvhNode]) -> Vec<BvhPair> {
    debug_assert!(!tree.is_empty());
    if tree.len() == 1 {
        let leaf = tree[0];
        let end = leaf.offset + leaf.count;
        return vec![BvhPair {
            left_min: leaf.min,
            left: leaf.offset,
            left_max: leaf.max,
            right: end,
            right_min: leaf.min,
            left_count: PAIR_LEAF | leaf.count,
            right_max: leaf.max,
            right_count: PAIR_LEAF,
        }];
    }
    let mut index = vec![0u32; tree.len()];
    let mut count = 0;
    for (i, n) in tree.iter().enumerate() {
        if n.count == 0 {
            index[i] = count;
            count += 1;
        }
    }
    // A child's reference and count field.
    let child = |c: usize| match tree[c].count {
        0 => (index[c], 0),
        n => (tree[c].offset, PAIR_LEAF | n),
    };
    let mut out = Vec::with_capacity(count as usize);
    for (i, n) in tree.iter().enumerate().filter(|(_, n)| n.count == 0) {
        let (l, r) = (i + 1, n.offset as usize);
        let ((left, left_count), (right, right_count)) = (child(l), child(r));
        out.push(BvhPair {
            left_min: tree[l].min,
            left,
            left_max: tree[l].max,
            right,
            right_min: tree[r].min,
            left_count,
            right_max: tree[r].max,
            right_count,
        });
    }
    out
}

/// How many pairs `pairs(tree)` makes.
pub fn pair_count(tree: &[BvhNode]) -> usize {
    tree.iter().filter(|n| n.count == 0).count().max(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::bvh;
    use crate::scene::Triangle;
    use glam::Vec3;

    fn triangles(n: usize) -> Vec<Triangle> {
        (0..n)
            .map(|i| {
                let x = (i as f32 * 0.37).sin() * 10.0;
                let y = (i as f32 * 0.73).cos() * 10.0;
                let p = Vec3::new(x, y, i as f32 * 0.01);
                Triangle { p: [p, p + Vec3::X, p + Vec3::Y], n: [Vec3::Z; 3], material: 0 }
            })
            .collect()
    }

    /// Walks the pairs from the root: the leaves it reaches (first triangle, count), sorted;
    /// checks that sibling leaves are contiguous.
    fn leaves(pairs: &[BvhPair]) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        let mut stack = vec![0u32];
        while let Some(p) = stack.pop() {
            let p = pairs[p as usize];
            for (child, count) in [(p.left, p.left_count), (p.right, p.right_count)] {
                if count == 0 {
                    stack.push(child);
                } else {
                    out.push((child, count & !PAIR_LEAF));
                }
            }
            if p.left_count != 0 && p.right_count != 0 {
                assert_eq!(p.right, p.left + (p.left_count & !PAIR_LEAF), "sibling leaves are contiguous");
            }
        }
        out.sort();
        out
    }

    #[test]
    fn pairs_reach_every_leaf_of_the_tree_once() {
        for n in [1, 3, 4, 5, 100, 1000] {
            let b = bvh::build(&triangles(n));
            let p = pairs(&b.nodes);
            let interior = b.nodes.iter().filter(|n| n.count == 0).count();
            assert_eq!(p.len(), interior.max(1), "{n} triangles");
            assert_eq!(p.len(), pair_count(&b.nodes));
            let mut expected: Vec<(u32, u32)> =
                b.nodes.iter().filter(|n| n.count > 0).map(|n| (n.offset, n.count)).collect();
            if b.nodes.len() == 1 {
                expected.push((n as u32, 0));
            }
            expected.sort();
            assert_eq!(leaves(&p), expected, "{n} triangles");
            let covered: u32 = leaves(&p).iter().map(|l| l.1).sum();
            assert_eq!(covered, n as u32);
        }
    }

    #[test]
    fn a_child_keeps_its_node_box() {
        let b = bvh::build(&triangles(200));
        let p = pairs(&b.nodes);
        let root = b.nodes[0];
        let right = b.nodes[root.offset as usize];
        assert_eq!((p[0].left_min, p[0].left_max), (b.nodes[1].min, b.nodes[1].max));
        assert_eq!((p[0].right_min, p[0].right_max), (right.min, right.max));
    }
}
