//! Disjoint sets (union–find) over items `0..n`, for connected components (junction lines,
//! the interface graph), watershed basins and the spanning forest of the Delaunay watershed.
//!
//! Which root a merge keeps is the caller's choice ([`UnionFind::union_keep_smaller`] or
//! [`UnionFind::attach`]), because component numbering and basin labels depend on it; path
//! halving in [`UnionFind::find`] changes only the shape of the trees, never which root an item
//! reaches, so it cannot change any result.

/// A forest over items `0..len`, each tree one set named by its root (`parent[root] == root`).
/// Indices are `u32`: the largest sets are voxels and Delaunay nodes, and half the memory of
/// `usize` matters there.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons `{0}, …, {n − 1}`.
    pub fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect() }
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// Whether there are no items.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// Adds the singleton `{len}` and returns its index.
    pub fn push(&mut self) -> u32 {
        let item = self.parent.len() as u32;
        self.parent.push(item);
        item
    }

    /// The root of `item`'s set, halving the path on the way (each visited node is relinked to
    /// its grandparent).
    #[inline]
    pub fn find(&mut self, mut item: u32) -> u32 {
        while self.parent[item as usize] != item {
            let grand = self.parent[self.parent[item as usize] as usize];
            self.parent[item as usize] = grand;
            item = grand;
        }
        item
    }

    /// Makes root `child` a child of root `parent`: the merged set keeps `parent` as its root.
    /// Both must be roots (results of [`UnionFind::find`]).
    #[inline]
    pub fn attach(&mut self, child: u32, parent: u32) {
        debug_assert!(self.parent[child as usize] == child && self.parent[parent as usize] == parent);
        self.parent[child as usize] = parent;
    }

    /// Merges the sets of `a` and `b`, keeping the smaller root (so roots, and the component
    /// numbering derived from them, do not depend on the order of the merges' arguments);
    /// returns the root of the merged set.
    pub fn union_keep_smaller(&mut self, a: u32, b: u32) -> u32 {
        let (ra, rb) = (self.find(a), self.find(b));
        let (keep, child) = if ra <= rb { (ra, rb) } else { (rb, ra) };
        self.parent[child as usize] = keep;
        keep
    }

    /// The component of each item, numbered `0, 1, …` in order of each component's smallest
    /// item, and the number of components.
    pub fn components(&mut self) -> (Vec<usize>, usize) {
        let n = self.parent.len();
        let mut id = vec![usize::MAX; n];
        let mut component = vec![0; n];
        let mut count = 0;
        for item in 0..n {
            let root = self.find(item as u32) as usize;
            if id[root] == usize::MAX {
                id[root] = count;
                count += 1;
            }
            component[item] = id[root];
        }
        (component, count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smaller_roots_win_and_components_follow_first_items() {
        let mut sets = UnionFind::new(7);
        assert_eq!(sets.union_keep_smaller(5, 3), 3);
        assert_eq!(sets.union_keep_smaller(6, 1), 1);
        assert_eq!(sets.union_keep_smaller(3, 6), 1);
        assert_eq!(sets.union_keep_smaller(1, 5), 1);
        assert_eq!((0..7).map(|i| sets.find(i)).collect::<Vec<_>>(), [0, 1, 2, 1, 4, 1, 1]);
        assert_eq!(sets.components(), (vec![0, 1, 2, 1, 3, 1, 1], 4));
    }

    #[test]
    fn attach_keeps_the_named_parent_and_push_grows() {
        let mut sets = UnionFind::default();
        let (a, b, c) = (sets.push(), sets.push(), sets.push());
        assert_eq!((a, b, c, sets.len()), (0, 1, 2, 3));
        sets.attach(a, c);
        let root = sets.find(b);
        sets.attach(root, c);
        assert_eq!([0, 1, 2].map(|i| sets.find(i)), [2, 2, 2]);
    }
}
