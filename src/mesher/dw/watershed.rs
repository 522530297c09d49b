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
pub fn place_seeds(
    centroids: &[[f64; 3]],
    centroid_label: impl Fn(usize) -> Label + Sync,
    targets: &[(Label, [f64; 3])],
) -> Option<Vec<(u32, Label)>> {
    let mut taken = vec![false; centroids.len()];
    let mut seeds = Vec::with_capacity(targets.len());
    let d2 = |c: &[f64; 3], p: [f64; 3]| (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) + (c[2] - p[2]).powi(2);
    const CHUNK: usize = 8192;
    for &(label, p) in targets {
        // The free node of least (squared distance, index).
        let nearest = centroids
            .par_chunks(CHUNK)
            .enumerate()
            .filter_map(|(chunk, cs)| {
                let mut best: Option<(f64, usize)> = None;
                for (o, c) in cs.iter().enumerate() {
                    let n = chunk * CHUNK + o;
                    if taken[n] {
                        continue;
                    }
                    let d = d2(c, p);
                    // Strictly less: the first (least index) of equal distances stays.
                    if best.is_none_or(|(bd, _)| d.total_cmp(&bd).is_lt()) {
                        best = Some((d, n));
                    }
                }
                best
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))?;
        let best = if centroid_label(nearest.1) == label {
            nearest.1
        } else {
            centroids
                .par_iter()
                .enumerate()
                .filter(|(n, _)| !taken[*n])
                .map(|(n, c)| (centroid_label(n) != label, d2(c, p), n))
                .min_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)))?
                .2
        };
        taken[best] = true;
        seeds.push((best as u32, label));
    }
    Some(seeds)
}

/// Link indices by decreasing weight, ties by increasing index — the order of
/// `weights[b].total_cmp(&weights[a]).then(a.cmp(&b))`. Sorting (key, index) pairs with the
/// weight as an integer key is cache-friendly and needs no indirection in the comparisons; the
/// key is `f64::total_cmp`'s order (sign-flipped bits), inverted so that ascending means
/// decreasing.
fn decreasing_weight_order(weights: &[f64]) -> Vec<u32> {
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
    let order = decreasing_weight_order(weights);
    // The trees of the forest, and the seed label each root carries.
    let mut forest = UnionFind::new(num_nodes);
    let mut root_label: Vec<Option<Label>> = vec![None; num_nodes];
    for &(node, label) in seeds {
        root_label[node as usize] = Some(label);
    }
    for e in order {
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
