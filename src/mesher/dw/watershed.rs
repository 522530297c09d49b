//! Seeded watershed on a weighted dual graph (SN §A.3.5): seed placement and a
//! maximum-spanning-forest flood, shared by the 2D and 3D meshers. Plain arrays in, one label per
//! node out; deterministic whatever the thread count.

use rayon::prelude::*;

use crate::core::{Label, UnionFind};

/// Chooses one seed node per target `(label, point)`: the node whose centroid is nearest to the
/// label's EDT maximum (SN §A.3.5), with **no collision**: labels are served in the order given,
/// and each takes the best node not already taken by an earlier label, by the key
/// (centroid voxel not of this label, squared distance to the point, node index). A label thus
/// gets the nearest free simplex whose centroid lies in its own region, and only when none is
/// free, the nearest free simplex at all — so no cell can vanish because two seeds fall in the
/// same simplex. `centroid_label(n)` is the label of the voxel at node `n`'s centroid; it is
/// asked for the nearest free node, and for every node only when that one is not of the label
/// (the nearest node of the label then wins; otherwise the nearest one already has the least
/// key). Returns `(node, label)` pairs in target order, or `None` when there are fewer nodes than
/// labels.
///
/// Cost: the nearest-node queries search rings of buckets of a uniform grid around the point
/// ([`Buckets`]), so placing `L` seeds among `N` nodes is `O(N + L·k)` with `k` the nodes near each
/// point, not `O(L·N)` (a full scan per label made this stage quadratic at thousands of cells).
pub fn place_seeds(
    centroids: &[[f64; 3]],
    centroid_label: impl Fn(usize) -> Label + Sync,
    targets: &[(Label, [f64; 3])],
) -> Option<Vec<(u32, Label)>> {
    let mut taken = vec![false; centroids.len()];
    let mut seeds = Vec::with_capacity(targets.len());
    let buckets = Buckets::new(centroids);
    for &(label, p) in targets {
        // The free node of least (squared distance, index).
        let nearest = buckets.nearest(centroids, p, |n| !taken[n])?;
        let best = if centroid_label(nearest) == label {
            nearest
        } else {
            // The nearest free node of the label, if the label has one; else the nearest free.
            buckets.nearest(centroids, p, |n| !taken[n] && centroid_label(n) == label).unwrap_or(nearest)
        };
        taken[best] = true;
        seeds.push((best as u32, label));
    }
    Some(seeds)
}

/// A uniform grid of cubic buckets over the bounding box of the node centroids (about
/// [`Buckets::NODES_PER_BUCKET`] nodes each), nodes listed per bucket in increasing index.
struct Buckets {
    lo: [f64; 3],
    side: f64,
    dims: [usize; 3],
    /// Nodes of bucket `b`: `nodes[start[b]..start[b + 1]]`.
    start: Vec<usize>,
    nodes: Vec<u32>,
}

impl Buckets {
    const NODES_PER_BUCKET: f64 = 8.0;

    fn new(centroids: &[[f64; 3]]) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for c in centroids {
            for a in 0..3 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
        if centroids.is_empty() {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        let extent: [f64; 3] = std::array::from_fn(|a| (hi[a] - lo[a]).max(0.0));
        let volume = extent.iter().map(|e| e.max(1e-9)).product::<f64>();
        let buckets = (centroids.len() as f64 / Self::NODES_PER_BUCKET).max(1.0);
        let side = (volume / buckets).cbrt().max(extent.iter().fold(0.0f64, |m, e| m.max(*e)) / 1024.0).max(1e-9);
        let dims: [usize; 3] = std::array::from_fn(|a| ((extent[a] / side) as usize + 1).min(1024));
        let mut this = Self { lo, side, dims, start: Vec::new(), nodes: Vec::new() };
        let count = dims[0] * dims[1] * dims[2];
        let index: Vec<usize> = centroids.iter().map(|c| this.flat(this.cell(*c))).collect();
        let mut start = vec![0usize; count + 1];
        index.iter().for_each(|&b| start[b + 1] += 1);
        for b in 0..count {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut nodes = vec![0u32; centroids.len()];
        for (n, &b) in index.iter().enumerate() {
            nodes[fill[b]] = n as u32;
            fill[b] += 1;
        }
        this.start = start;
        this.nodes = nodes;
        this
    }

    /// The bucket of point `p` (clamped into the grid).
    fn cell(&self, p: [f64; 3]) -> [usize; 3] {
        std::array::from_fn(|a| {
            let t = ((p[a] - self.lo[a]) / self.side).floor();
            if t.is_nan() || t < 0.0 { 0 } else { (t as usize).min(self.dims[a] - 1) }
        })
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }

    /// The node of least (squared distance to `p`, index) among those `accept`s, exactly: rings of
    /// buckets (Chebyshev distance `r` from `p`'s bucket) are searched until every unsearched node
    /// is farther than the best found.
    fn nearest(&self, centroids: &[[f64; 3]], p: [f64; 3], accept: impl Fn(usize) -> bool) -> Option<usize> {
        let c = self.cell(p);
        let mut best: Option<(f64, usize)> = None;
        let max_ring = self.dims.iter().copied().max().unwrap_or(1);
        for r in 0..=max_ring {
            let range = |a: usize| c[a].saturating_sub(r)..=(c[a] + r).min(self.dims[a] - 1);
            for z in range(0) {
                for y in range(1) {
                    for x in range(2) {
                        let on_shell = [z, y, x].iter().zip(&c).any(|(&i, &ci)| i.abs_diff(ci) == r);
                        if !on_shell {
                            continue;
                        }
                        let b = self.flat([z, y, x]);
                        for &n in &self.nodes[self.start[b]..self.start[b + 1]] {
                            let n = n as usize;
                            if !accept(n) {
                                continue;
                            }
                            let q = centroids[n];
                            let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2);
                            if best.is_none_or(|(bd, bn)| d.total_cmp(&bd).then(n.cmp(&bn)).is_lt()) {
                                best = Some((d, n));
                            }
                        }
                    }
                }
            }
            // Distance from p to the nearest bucket not yet searched (faces at the grid's border
            // have nothing beyond them).
            let mut bound = f64::INFINITY;
            for a in 0..3 {
                if c[a] >= r + 1 {
                    bound = bound.min(p[a] - (self.lo[a] + (c[a] - r) as f64 * self.side));
                }
                if c[a] + r + 1 < self.dims[a] {
                    bound = bound.min(self.lo[a] + (c[a] + r + 1) as f64 * self.side - p[a]);
                }
            }
            if bound == f64::INFINITY {
                break;
            }
            if let Some((d, _)) = best
                && bound > 0.0
                && d < bound * bound
            {
                break;
            }
        }
        best.map(|(_, n)| n)
    }
}

/// Link indices by decreasing weight, ties by increasing index — the order of
/// `weights[b].total_cmp(&weights[a]).then(a.cmp(&b))`. Sorting (key, index) pairs with the
/// weight as an integer key is cache-friendly and needs no indirection in the comparisons; the
/// key is `f64::total_cmp`'s order (sign-flipped bits), inverted so that ascending means
/// decreasing.
pub(crate) fn decreasing_weight_order(weights: &[f64]) -> Vec<u32> {
    let total_order_key = |w: f64| {
        let bits = w.to_bits();
        if bits >> 63 == 1 { !bits } else { bits | 1 << 63 }
    };
    let mut keyed: Vec<(u64, u32)> =
        weights.par_iter().enumerate().map(|(e, &w)| (!total_order_key(w), e as u32)).collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, e)| e).collect()
}

/// Seeded watershed by a maximum spanning forest (Kruskal): links are visited by decreasing
/// weight (ties by increasing link index); a link joins its two trees unless both already carry
/// different seed labels, and a merged tree keeps the seed label it had. Every tree ends up rooted
/// at exactly one seed when the graph is connected; a node in a component without any seed gets
/// `unreached`. Links that join a node to itself are ignored.
pub fn seeded_msf(
    num_nodes: usize,
    links: &[[u32; 2]],
    weights: &[f64],
    seeds: &[(u32, Label)],
    unreached: Label,
) -> Vec<Label> {
    flood(num_nodes, links, &decreasing_weight_order(weights), seeds, unreached)
}

/// [`seeded_msf`] with the links' visiting order given (`order`, from
/// [`decreasing_weight_order`]), so that a second flood with more seeds does not sort again.
pub(crate) fn flood(
    num_nodes: usize,
    links: &[[u32; 2]],
    order: &[u32],
    seeds: &[(u32, Label)],
    unreached: Label,
) -> Vec<Label> {
    // The trees of the forest, and the seed label each root carries.
    let mut forest = UnionFind::new(num_nodes);
    let mut root_label: Vec<Option<Label>> = vec![None; num_nodes];
    for &(node, label) in seeds {
        root_label[node as usize] = Some(label);
    }
    for &e in order {
        let [a, b] = links[e as usize];
        let (ra, rb) = (forest.find(a), forest.find(b));
        if ra == rb {
            continue;
        }
        let (la, lb) = (root_label[ra as usize], root_label[rb as usize]);
        if la.is_some() && lb.is_some() {
            continue;
        }
        // Attach the unseeded tree under the other root (deterministic: no rank heuristic needed
        // for correctness; path halving keeps it fast).
        let (child, parent) = if la.is_some() { (rb, ra) } else { (ra, rb) };
        forest.attach(child, parent);
        root_label[parent as usize] = la.or(lb);
    }
    (0..num_nodes as u32)
        .map(|n| {
            let r = forest.find(n);
            root_label[r as usize].unwrap_or(unreached)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flood_cuts_the_weakest_link_between_seeds() {
        // Path 0 - 1 - 2 - 3 - 4 with weights 5, 1, 4, 3; seeds at 0 (label 7) and 4 (label 9):
        // the cut is the weakest link (1–2).
        let links = [[0, 1], [1, 2], [2, 3], [3, 4]];
        let labels = seeded_msf(5, &links, &[5.0, 1.0, 4.0, 3.0], &[(0, 7), (4, 9)], 0);
        assert_eq!(labels, vec![7, 7, 9, 9, 9]);
    }

    /// The integer keys order links exactly as `f64::total_cmp` on the weights (decreasing, ties
    /// by index), zeros of both signs, subnormals and infinities included.
    #[test]
    fn link_order_is_decreasing_weight_then_index() {
        let weights: Vec<f64> = vec![0.5, 0.0, -0.0, 3.25, 0.5, 1e-310, 3.25, 7.0, 0.25, f64::INFINITY, -1.0, 0.0];
        let mut want: Vec<u32> = (0..weights.len() as u32).collect();
        want.sort_by(|&a, &b| weights[b as usize].total_cmp(&weights[a as usize]).then(a.cmp(&b)));
        assert_eq!(decreasing_weight_order(&weights), want);
        assert_eq!(want[..3], [9, 7, 3]);
    }

    /// The seeds equal the documented rule evaluated by brute force (every free node keyed by
    /// (not of the label, squared distance, index)), on lattice centroids full of distance ties,
    /// with labels that often miss their nearest node.
    #[test]
    fn seeds_follow_the_key_on_ties() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for trial in 0..50 {
            let n = 20_000 + (next() % 5000) as usize;
            let centroids: Vec<[f64; 3]> =
                (0..n).map(|_| [(next() % 12) as f64, (next() % 12) as f64, (next() % 12) as f64]).collect();
            let labels: Vec<Label> = (0..n).map(|_| (next() % 5) as Label).collect();
            let targets: Vec<(Label, [f64; 3])> = (0..6)
                .map(|t| (t as Label, [(next() % 12) as f64 + 0.5 * (trial % 2) as f64, (next() % 12) as f64, 3.0]))
                .collect();
            let got = place_seeds(&centroids, |k| labels[k], &targets).unwrap();
            let mut taken = vec![false; n];
            for (&(label, p), &(node, seed_label)) in targets.iter().zip(&got) {
                let want = (0..n)
                    .filter(|&k| !taken[k])
                    .min_by(|&a, &b| {
                        let key = |k: usize| {
                            let c = centroids[k];
                            (labels[k] != label, (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2))
                        };
                        let (ka, kb) = (key(a), key(b));
                        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(a.cmp(&b))
                    })
                    .unwrap();
                assert_eq!((node as usize, seed_label), (want, label), "trial {trial}");
                taken[want] = true;
            }
        }
    }

    #[test]
    fn seeds_never_collide() {
        let centroids = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]];
        let labels = [1, 1, 2];
        // Both targets nearest to node 0; label 2's own region is node 2.
        let label_of = |n: usize| labels[n];
        let seeds = place_seeds(&centroids, label_of, &[(1, [0.0; 3]), (2, [0.0; 3])]).unwrap();
        assert_eq!(seeds, vec![(0, 1), (2, 2)]);
        // A label with no node of its own takes the nearest free one.
        let seeds = place_seeds(&centroids, label_of, &[(1, [0.0; 3]), (5, [0.0; 3])]).unwrap();
        assert_eq!(seeds, vec![(0, 1), (1, 5)]);
        assert!(place_seeds(&centroids[..1], label_of, &[(1, [0.0; 3]), (2, [0.0; 3])]).is_none());
    }
}
