//! Binned-SAH BVH, built on the host and flattened depth-first (bvh_pairs gives the GPU its form).

use super::Triangle;
use glam::Vec3;
use std::time::Instant;

/// Bins per axis when searching for a split.
const BINS: usize = 16;
/// Largest leaf that SAH may choose; more triangles are split even if SAH prefers a leaf.
const MAX_LEAF: usize = 4;
/// Deepest level built; the GPU traversal stack (shaders/shared/intersect.wgsl BVH_STACK, 32
/// entries) must stay deeper than this. SAH trees of 1M triangles reach depth 24; deeper
/// subtrees end in larger leaves.
pub const MAX_DEPTH: u32 = 30;
/// Cost of a node visit relative to one triangle test.
const TRAVERSAL_COST: f32 = 1.0;

/// A node of the binary tree (the GPU's form is `bvh_pairs::pairs`). Interior: the left child
/// follows at index+1, the right child is at `offset`. Leaf: triangles `offset .. offset + count`
/// of the reordered triangle arrays.
#[derive(Clone, Copy, Debug, Default)]
pub struct BvhNode {
    /// Lower corner of the bounds, meters.
    pub min: [f32; 3],
    /// Right child (interior) or first triangle (leaf).
    pub offset: u32,
    /// Upper corner of the bounds, meters.
    pub max: [f32; 3],
    /// Triangles (0 for interior nodes).
    pub count: u32,
}

pub struct Bvh {
    pub nodes: Vec<BvhNode>,
    /// Triangle indices in leaf order: leaf triangle k is `triangles[order[k]]`.
    pub order: Vec<u32>,
    pub depth: u32,
    pub build_seconds: f64,
}

impl Bvh {
    pub fn bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<BvhNode>() + self.order.len() * 4
    }
}

#[derive(Clone, Copy)]
struct Aabb {
    lo: Vec3,
    hi: Vec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb { lo: Vec3::splat(f32::INFINITY), hi: Vec3::splat(f32::NEG_INFINITY) };
    fn grow(&mut self, other: &Aabb) {
        self.lo = self.lo.min(other.lo);
        self.hi = self.hi.max(other.hi);
    }
    fn grow_point(&mut self, p: Vec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }
    fn half_area(&self) -> f32 {
        let d = (self.hi - self.lo).max(Vec3::ZERO);
        d.x * d.y + d.y * d.z + d.z * d.x
    }
}

struct Builder {
    bounds: Vec<Aabb>,
    centroids: Vec<Vec3>,
    order: Vec<u32>,
    nodes: Vec<BvhNode>,
    depth: u32,
    /// Largest leaf that SAH may choose.
    max_leaf: usize,
}

/// A BVH over `triangles`.
pub fn build(triangles: &[Triangle]) -> Bvh {
    build_split(triangles, &[])
}

/// A BVH whose root separates the triangles `apart` marks from the others (empty: no split), each
/// side its own SAH tree: a moving scene's moving triangles, so that refitting their boxes over
/// time (`refit`) leaves the static ones' boxes as they are.
pub fn build_split(triangles: &[Triangle], apart: &[bool]) -> Bvh {
    let bounds: Vec<Aabb> = triangles
        .iter()
        .map(|t| {
            let mut b = Aabb::EMPTY;
            t.p.iter().for_each(|p| b.grow_point(*p));
            b
        })
        .collect();
    build_over(bounds, apart, MAX_LEAF)
}

/// A BVH over boxes (lower and upper corners) with one box per leaf: the top level over
/// instances, where a leaf entry costs a whole traversal of its mesh's tree, not one triangle
/// test. Where SAH would reach MAX_DEPTH with more than one box left, the tree is built by
/// median splits instead, whose depth is log2 of the count (`TOP_LEVEL_DEPTH` at most).
pub fn build_boxes(boxes: &[(Vec3, Vec3)]) -> Bvh {
    let bounds: Vec<Aabb> = boxes.iter().map(|&(lo, hi)| Aabb { lo, hi }).collect();
    let sah = build_over(bounds.clone(), &[], 1);
    if sah.nodes.iter().all(|n| n.count <= 1) {
        return sah;
    }
    let mut median = build_over(bounds, &[], 0);
    median.build_seconds += sah.build_seconds;
    median
}

/// Deepest top level over instances: median splits of at most 2^31 (the triangle ids).
pub const TOP_LEVEL_DEPTH: u32 = 32;

/// `max_leaf` 0: one box per leaf by median splits, however deep.
fn build_over(bounds: Vec<Aabb>, apart: &[bool], max_leaf: usize) -> Bvh {
    let start = Instant::now();
    let count = bounds.len();
    let centroids = bounds.iter().map(|b| 0.5 * (b.lo + b.hi)).collect();
    let mut order: Vec<u32> = (0..count as u32).collect();
    order.sort_by_key(|&t| apart.get(t as usize).copied().unwrap_or(false));
    let split = order.partition_point(|&t| !apart.get(t as usize).copied().unwrap_or(false));
    let mut builder = Builder {
        bounds,
        centroids,
        order,
        nodes: Vec::with_capacity(2 * count.div_ceil(max_leaf.max(1)) + 1),
        depth: 0,
        max_leaf,
    };
    if split == 0 || split == count {
        builder.node(0, count, 1);
    } else {
        // A root over the two sides, its boxes the union of theirs.
        builder.nodes.push(BvhNode::default());
        builder.node(0, split, 2);
        let right = builder.node(split, count, 2);
        let (l, r) = (builder.nodes[1], builder.nodes[right as usize]);
        let lo = Vec3::from(l.min).min(r.min.into());
        let hi = Vec3::from(l.max).max(r.max.into());
        builder.nodes[0] = BvhNode { min: lo.into(), max: hi.into(), offset: right, count: 0 };
    }
    Bvh {
        nodes: builder.nodes,
        order: builder.order,
        depth: builder.depth,
        build_seconds: start.elapsed().as_secs_f64(),
    }
}

/// `bvh`'s nodes with their boxes refitted to `bounds` (lower and upper corner of each triangle,
/// in the order `bvh` was built from), keeping its topology and leaf order: the tree of one time
/// segment of a moving scene.
pub fn refit(bvh: &Bvh, bounds: &[(Vec3, Vec3)]) -> Vec<BvhNode> {
    let mut nodes = bvh.nodes.clone();
    // Children follow their parent in the depth-first layout: a backward sweep meets them first.
    for i in (0..nodes.len()).rev() {
        let n = nodes[i];
        let count = n.count;
        let mut b = Aabb::EMPTY;
        if count > 0 {
            for &t in &bvh.order[n.offset as usize..(n.offset + count) as usize] {
                let (lo, hi) = bounds[t as usize];
                b.grow(&Aabb { lo, hi });
            }
        } else {
            for child in [i + 1, n.offset as usize] {
                b.grow(&Aabb { lo: nodes[child].min.into(), hi: nodes[child].max.into() });
            }
        }
        nodes[i].min = b.lo.into();
        nodes[i].max = b.hi.into();
    }
    nodes
}

impl Builder {
    /// Builds the subtree over `order[start..end]` and returns its node index.
    fn node(&mut self, start: usize, end: usize, depth: u32) -> u32 {
        self.depth = self.depth.max(depth);
        let index = self.nodes.len() as u32;
        let mut bounds = Aabb::EMPTY;
        let mut cbounds = Aabb::EMPTY;
        for &t in &self.order[start..end] {
            bounds.grow(&self.bounds[t as usize]);
            cbounds.grow_point(self.centroids[t as usize]);
        }
        self.nodes.push(BvhNode { min: bounds.lo.into(), max: bounds.hi.into(), ..Default::default() });
        let n = end - start;
        let split = if self.max_leaf == 0 && n > 1 {
            Some(self.median_split(start, end, &cbounds))
        } else if n > 1 && depth < MAX_DEPTH {
            self.find_split(start, end, &bounds, &cbounds)
        } else {
            None
        };
        let mid = match split {
            Some((mid, cost)) if n > self.max_leaf || cost < n as f32 => mid,
            _ => {
                self.nodes[index as usize].offset = start as u32;
                self.nodes[index as usize].count = n as u32;
                return index;
            }
        };
        self.node(start, mid, depth + 1);
        let right = self.node(mid, end, depth + 1);
        let node = &mut self.nodes[index as usize];
        node.offset = right;
        index
    }

    /// The split at the median centroid along the widest axis of the centroids' bounds.
    fn median_split(&mut self, start: usize, end: usize, cbounds: &Aabb) -> (usize, f32) {
        let extent = cbounds.hi - cbounds.lo;
        let axis = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = (end - start) / 2;
        let centroids = &self.centroids;
        self.order[start..end]
            .select_nth_unstable_by(mid, |&a, &b| centroids[a as usize][axis].total_cmp(&centroids[b as usize][axis]));
        (start + mid, f32::INFINITY)
    }

    /// The best binned-SAH split: (partition point, cost in triangle tests). Falls back to
    /// a median split when all centroids coincide.
    fn find_split(&mut self, start: usize, end: usize, bounds: &Aabb, cbounds: &Aabb) -> Option<(usize, f32)> {
        let extent = cbounds.hi - cbounds.lo;
        let parent_area = bounds.half_area().max(f32::MIN_POSITIVE);
        let mut best: Option<(usize, usize, f32)> = None; // (axis, bin, cost)
        for axis in 0..3 {
            if extent[axis].is_nan() || extent[axis] <= 0.0 {
                continue;
            }
            let scale = BINS as f32 / extent[axis];
            let bin_of = |c: Vec3| (((c[axis] - cbounds.lo[axis]) * scale) as usize).min(BINS - 1);
            let mut counts = [0usize; BINS];
            let mut boxes = [Aabb::EMPTY; BINS];
            for &t in &self.order[start..end] {
                let b = bin_of(self.centroids[t as usize]);
                counts[b] += 1;
                boxes[b].grow(&self.bounds[t as usize]);
            }
            // Sweep from the right to get the area and count right of each plane.
            let mut right_cost = [0.0f32; BINS];
            let (mut acc, mut count) = (Aabb::EMPTY, 0);
            for i in (1..BINS).rev() {
                acc.grow(&boxes[i]);
                count += counts[i];
                right_cost[i] = acc.half_area() * count as f32;
            }
            let (mut acc, mut count) = (Aabb::EMPTY, 0);
            for i in 0..BINS - 1 {
                acc.grow(&boxes[i]);
                count += counts[i];
                if count == 0 || count == end - start {
                    continue;
                }
                let cost = TRAVERSAL_COST + (acc.half_area() * count as f32 + right_cost[i + 1]) / parent_area;
                if best.is_none_or(|b| cost < b.2) {
                    best = Some((axis, i, cost));
                }
            }
        }
        let Some((axis, bin, cost)) = best else {
            // All centroids at one point: split by position in the list.
            return Some((start + (end - start) / 2, f32::INFINITY));
        };
        let scale = BINS as f32 / extent[axis];
        let lo = cbounds.lo[axis];
        let centroids = &self.centroids;
        let slice = &mut self.order[start..end];
        let mut left = 0;
        for i in 0..slice.len() {
            let b = (((centroids[slice[i] as usize][axis] - lo) * scale) as usize).min(BINS - 1);
            if b <= bin {
                slice.swap(i, left);
                left += 1;
            }
        }
        Some((start + left, cost))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every box in exactly one leaf of its own, leaves in `order`.
    fn assert_one_box_per_leaf(bvh: &Bvh, count: usize) {
        let leaves: Vec<&BvhNode> = bvh.nodes.iter().filter(|n| n.count > 0).collect();
        assert!(leaves.iter().all(|n| n.count == 1), "a leaf holds more than one box");
        let mut seen: Vec<u32> = leaves.iter().map(|n| bvh.order[n.offset as usize]).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..count as u32).collect::<Vec<_>>());
    }

    #[test]
    fn the_top_level_has_one_box_per_leaf_even_where_sah_would_go_too_deep() {
        let unit = |x: f32| (Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 1.0, 1.0));
        let spread: Vec<_> = (0..200).map(|i| unit(2.0 * i as f32)).collect();
        let top = build_boxes(&spread);
        assert_one_box_per_leaf(&top, spread.len());
        // Boxes at 2^i: SAH goes deep (27 levels); the median build, its fallback, is balanced.
        let skewed: Vec<_> = (0..100).map(|i| unit(2f32.powi(i))).collect();
        let top = build_boxes(&skewed);
        assert_one_box_per_leaf(&top, skewed.len());
        assert!(top.depth <= MAX_DEPTH, "depth {}", top.depth);
        let median = build_over(skewed.iter().map(|&(lo, hi)| Aabb { lo, hi }).collect(), &[], 0);
        assert_one_box_per_leaf(&median, skewed.len());
        assert_eq!(median.depth, 1 + 100f32.log2().ceil() as u32, "a balanced tree");
    }
}
