//! Contact seeds: the image contacts a watershed missed, given back to it. Where many cells meet,
//! a small contact (a few voxel faces between two cells that touch near a junction) can be
//! flooded by a third cell whose seed reaches it first, so the mesh lacks an interface the image
//! has. For each such pair the watershed is given one more seed on each side of the link that
//! best stands for the contact, and floods again. Dimension-agnostic (nodes are simplices, links
//! their shared facets), like [`super::watershed`].

use std::collections::{BTreeMap, BTreeSet};

use crate::core::Label;
use crate::image::LabelImage;
use crate::image::adjacency::ContactShape;
use crate::mesher::report::is_resolved_contact;

/// The contacts of `image` the mesh report checks ([`is_resolved_contact`]: at least
/// [`MIN_CONTACT_FACES`](crate::mesher::report::MIN_CONTACT_FACES) shared voxel faces in a patch
/// at least two faces wide; the image box counts as the medium 0), sorted.
pub fn image_contacts(image: &LabelImage) -> Vec<[Label; 2]> {
    contacts_of(&crate::image::adjacency::contact_shapes(image))
}

/// The resolved contacts ([`is_resolved_contact`]) of `shapes`
/// ([`crate::image::adjacency::contact_shapes`]), in their order.
pub fn contacts_of(shapes: &[([Label; 2], ContactShape)]) -> Vec<[Label; 2]> {
    shapes.iter().filter(|(_, shape)| is_resolved_contact(shape)).map(|&(pair, _)| pair).collect()
}

/// The seeds that give back the contacts the flood missed: for every resolved contact `{a, b}`
/// of `shapes` ([`contacts_of`]) that no link of `node_labels` joins (nor, for `b = 0`, a hull node of label `a`:
/// `hull_nodes`), the link `(t, u)` whose nodes' centroids lie in `a` and `b`
/// (`centroid_label`) with the least weight — the facet that lies most nearly on the label
/// boundary (ties by link index) — seeded `t → a`, `u → b`; failing such a link, the least-weight
/// link from a node whose centroid lies in one of the labels to a node the flood gave the other.
/// A pair with neither is below the resolution of the tessellation and gets none, as does a pair
/// whose link has a node already
/// seeded with another label (by `seeds` or an earlier pair): no node gets two seeds. Returns
/// the new seeds, in pair order, and the missed pairs left without them.
pub fn contact_seeds(
    links: &[[u32; 2]],
    weights: &[f64],
    node_labels: &[Label],
    hull_nodes: &[u32],
    seeds: &[(u32, Label)],
    shapes: &[([Label; 2], ContactShape)],
    centroid_label: impl Fn(usize) -> Label,
) -> (Vec<(u32, Label)>, Vec<[Label; 2]>) {
    let contacts = contacts_of(shapes);
    let normal = |a: Label, b: Label| if a < b { [a, b] } else { [b, a] };
    let mut present: BTreeSet<[Label; 2]> = BTreeSet::new();
    for &[t, u] in links {
        let (a, b) = (node_labels[t as usize], node_labels[u as usize]);
        if a != b {
            present.insert(normal(a, b));
        }
    }
    for &t in hull_nodes {
        let a = node_labels[t as usize];
        if a != 0 {
            present.insert([0, a]);
        }
    }
    let missed: BTreeSet<[Label; 2]> = contacts.iter().copied().filter(|p| !present.contains(p)).collect();
    if missed.is_empty() {
        return (Vec::new(), Vec::new());
    }
    // Per missed pair, its best link by (tier, weight, index), oriented so that the first node
    // goes to the pair's first label. Tier 0: both centroids in the pair's labels; tier 1: one
    // centroid in its label and the other node flooded with the other label.
    let mut best: BTreeMap<[Label; 2], (u8, f64, usize, [u32; 2])> = BTreeMap::new();
    let mut offer = |pair: [Label; 2], tier: u8, e: usize, oriented: [u32; 2]| {
        let w = weights[e];
        let better = best
            .get(&pair)
            .is_none_or(|&(bt, bw, be, _)| tier.cmp(&bt).then(w.total_cmp(&bw)).then(e.cmp(&be)).is_lt());
        if better {
            best.insert(pair, (tier, w, e, oriented));
        }
    };
    for (e, &[t, u]) in links.iter().enumerate() {
        let (a, b) = (centroid_label(t as usize), centroid_label(u as usize));
        let (fa, fb) = (node_labels[t as usize], node_labels[u as usize]);
        if a != b && missed.contains(&normal(a, b)) {
            offer(normal(a, b), 0, e, if a < b { [t, u] } else { [u, t] });
            continue;
        }
        // Tier 1: t's centroid in a, u flooded b (or the other way round).
        for (c, f, [x, y]) in [(a, fb, [t, u]), (b, fa, [u, t])] {
            if c != f && missed.contains(&normal(c, f)) {
                offer(normal(c, f), 1, e, if c < f { [x, y] } else { [y, x] });
            }
        }
    }
    let mut taken: BTreeMap<u32, Label> = seeds.iter().map(|&(n, l)| (n, l)).collect();
    let mut added = Vec::new();
    let mut unresolved = Vec::new();
    for pair in missed {
        let free = |n: u32, l: Label, taken: &BTreeMap<u32, Label>| taken.get(&n).is_none_or(|&s| s == l);
        match best.get(&pair) {
            Some(&(_, _, _, [t, u])) if free(t, pair[0], &taken) && free(u, pair[1], &taken) => {
                for (n, l) in [(t, pair[0]), (u, pair[1])] {
                    if taken.insert(n, l).is_none() {
                        added.push((n, l));
                    }
                }
            }
            _ => unresolved.push(pair),
        }
    }
    (added, unresolved)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesher::dw::watershed::seeded_msf;

    /// A chain of nodes 0–1–2–3–4 whose centroids lie in labels 1, 1, 2, 3, 3; seeds only for 1
    /// and 3 (node 0 and 4), so the flood gives node 2 to one of them and the image's contacts
    /// {1, 2} and {2, 3} are missed. The contact seeds put 2 back on the cheaper link of each pair
    /// and the second flood has both contacts.
    #[test]
    fn a_flooded_contact_gets_its_seed_pair_back() {
        let links = [[0, 1], [1, 2], [2, 3], [3, 4]];
        let weights = [5.0, 1.0, 0.5, 4.0];
        let centroid = [1, 1, 2, 3, 3];
        let seeds = vec![(0, 1), (4, 3)];
        let first = seeded_msf(5, &links, &weights, &seeds, 0);
        assert_eq!(first, vec![1, 1, 1, 3, 3]);
        let patch = |faces| ContactShape { faces, width_variance: 1.0 };
        let contacts = [([1, 2], patch(12)), ([1, 3], patch(40)), ([2, 3], patch(10))];
        let (added, unresolved) = contact_seeds(&links, &weights, &first, &[], &seeds, &contacts, |n| centroid[n]);
        // {1, 2}: link 1 (nodes 1, 2); {2, 3}: link 2 (nodes 2, 3), node 2 already seeded 2 by
        // the first pair; {1, 3} is present (nodes 2, 3 of the first flood).
        assert_eq!(added, vec![(1, 1), (2, 2), (3, 3)]);
        assert!(unresolved.is_empty());
        // A node seeded with another label blocks the pair.
        let blocked =
            contact_seeds(&links, &weights, &first, &[], &[(0, 1), (4, 3), (2, 9)], &contacts, |n| centroid[n]);
        assert_eq!(blocked, (vec![], vec![[1, 2], [2, 3]]));
        let mut all = seeds.clone();
        all.extend(added);
        let second = seeded_msf(5, &links, &weights, &all, 0);
        assert_eq!(second, vec![1, 1, 2, 3, 3]);
    }
}
