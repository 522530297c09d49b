//! The incremental Bowyer–Watson builder on flat arrays.
//!
//! Data: one [`Cell`] per tetrahedron, four vertex ids and four packed neighbour links
//! `(cell << 2) | face` (the neighbour's face index travels with the link, so updates need no
//! search). The convex hull is closed by a ghost vertex [`GHOST`]: every hull face `abc` carries
//! an *infinite cell* `(a, b, c, GHOST)` (in some slot order), so every cell has four neighbours.
//!
//! Orientation invariant: a finite cell has `orient3d > 0`; an infinite cell, with the ghost
//! replaced by a point `q`, has `orient3d > 0` exactly when `q` is strictly outside its hull face.
//!
//! Conflict (a point `p` lies in the perturbed circumsphere of a cell):
//! - finite cell: [`insphere_perturbed`];
//! - infinite cell over hull face `f`: `p` strictly outside `f`; if `p` is coplanar with `f`, the
//!   decision of the finite cell across `f`. The in-sphere of that cell restricted to the plane of
//!   `f` is the circumcircle of `f`, and its perturbed tie-break only depends on which side of `f`
//!   the fourth vertex lies, so both cells of `f` always agree and no boundary face of a cavity is
//!   ever coplanar with `p` — no flat tetrahedron can be created.
//!
//! Insertion: locate a conflicting cell by a remembering stochastic visibility walk from the
//! previous insertion, grow the cavity by depth-first search over conflicting neighbours, and
//! connect every cavity boundary face to `p`.

use super::predicates::{collinear, insphere_perturbed_k, orient3d_k, Exact, Point};

/// The ghost (infinite) vertex id.
pub const GHOST: u32 = u32::MAX;
/// Vertex id marking a deleted cell slot.
const DEAD: u32 = u32::MAX - 1;
/// Cell ids must fit in 30 bits (links pack the face index in the low 2 bits).
const MAX_CELLS: usize = 1 << 30;
/// An unset neighbour link.
const NO_LINK: u32 = u32::MAX;

/// One tetrahedron: vertex ids and packed neighbour links (`neighbour cell << 2 | its face`).
/// `n[i]` is across the face opposite `v[i]`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct Cell {
    pub v: [u32; 4],
    pub n: [u32; 4],
}

impl Cell {
    #[inline(always)]
    pub fn is_infinite(&self) -> bool {
        (self.v[0] == GHOST) | (self.v[1] == GHOST) | (self.v[2] == GHOST) | (self.v[3] == GHOST)
    }
    #[inline(always)]
    pub fn is_dead(&self) -> bool {
        self.v[0] == DEAD
    }
}

/// The result of point location.
enum Located {
    /// A cell whose (perturbed) circumsphere contains the point.
    Conflict(u32),
    /// The point coincides with this existing vertex.
    Duplicate(u32),
}

/// Why the builder could not start or had to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuildFailure {
    /// No four points span 3D; `has_triangle`: three non-collinear points exist.
    Flat { has_triangle: bool },
    /// The tessellation would exceed `2^30` cells (the link packing limit).
    TooManyCells,
    /// The walk or cavity exceeded its step budget (an internal invariant was broken).
    Internal,
}

/// A boundary face of the cavity, before its new cell is written.
#[derive(Clone, Copy)]
struct BoundaryFace {
    /// The new cell's vertices (the cavity cell with the facing vertex replaced by `p`).
    v: [u32; 4],
    /// Slot of `p` in `v` (the face index toward the outside).
    face: u8,
    /// Packed link to the outside cell's matching face.
    outside: u32,
}

/// The incremental triangulation.
pub struct Builder<'a> {
    /// Points in insertion order (cache locality); `original[i]` is the input index of
    /// point `i`, which sets its perturbation.
    points: &'a [Point],
    original: &'a [u32],
    exact: Exact,
    pub cells: Vec<Cell>,
    /// Per-cell visit stamp of the current insertion: `2·stamp` in conflict, `2·stamp+1` not.
    mark: Vec<u32>,
    stamp: u32,
    free: Vec<u32>,
    /// A live finite cell near the last inserted point: the walk's start.
    last: u32,
    rng: u64,
    // Scratch reused across insertions.
    stack: Vec<u32>,
    cavity: Vec<u32>,
    boundary: Vec<BoundaryFace>,
    edge_table: EdgeTable,
}

impl<'a> Builder<'a> {
    /// `points` are in insertion order, `original[i]` is the input index of point `i`. `exact`
    /// must be an integer mode only for points that satisfy its precondition.
    /// Starts from the first non-coplanar quadruple (taken in order: first point, first distinct
    /// point, first non-collinear point, first non-coplanar point); returns them.
    pub fn new(points: &'a [Point], original: &'a [u32], exact: Exact) -> Result<(Self, [u32; 4]), BuildFailure> {
        let pt = |k: usize| &points[k];
        let n = points.len();
        let i0 = 0usize;
        if n == 0 {
            return Err(BuildFailure::Flat { has_triangle: false });
        }
        let i1 = (1..n).find(|&k| pt(k) != pt(i0)).ok_or(BuildFailure::Flat { has_triangle: false })?;
        let i2 = (i1 + 1..n)
            .find(|&k| !collinear(pt(i0), pt(i1), pt(k)))
            .ok_or(BuildFailure::Flat { has_triangle: false })?;
        let i3 = (i2 + 1..n)
            .find(|&k| orient3d_k(pt(i0), pt(i1), pt(i2), pt(k), exact) != 0.0)
            .ok_or(BuildFailure::Flat { has_triangle: true })?;
        let seeds = [i0 as u32, i1 as u32, i2 as u32, i3 as u32];
        let (mut a, mut b, c, d) = (seeds[0], seeds[1], seeds[2], seeds[3]);
        if orient3d_k(&points[a as usize], &points[b as usize], &points[c as usize], &points[d as usize], exact) < 0.0 {
            std::mem::swap(&mut a, &mut b);
        }
        let n_est = points.len().saturating_mul(7).min(1 << 30);
        let mut builder = Builder {
            points,
            original,
            exact,
            cells: Vec::with_capacity(n_est),
            mark: Vec::with_capacity(n_est),
            stamp: 0,
            free: Vec::new(),
            last: 0,
            rng: 0x2545_F491_4F6C_DD1D,
            stack: Vec::new(),
            cavity: Vec::new(),
            boundary: Vec::new(),
            edge_table: EdgeTable::new(),
        };
        let tet = [a, b, c, d];
        builder.cells.push(Cell { v: tet, n: [NO_LINK; 4] });
        for i in 0..4 {
            // Replace v[i] by the ghost and swap two other slots: the ghost-replaced-by-q test
            // is then positive exactly when q is beyond face i.
            let mut v = tet;
            v[i] = GHOST;
            let (j, k) = match i {
                0 => (1, 2),
                1 => (0, 2),
                _ => (0, 1),
            };
            v.swap(j, k);
            builder.cells.push(Cell { v, n: [NO_LINK; 4] });
        }
        // Link the five cells by matching faces (each vertex triple appears exactly twice).
        for c0 in 0..5 {
            for f0 in 0..4 {
                if builder.cells[c0].n[f0] != NO_LINK {
                    continue;
                }
                let key0 = face_key(&builder.cells[c0].v, f0);
                'search: for c1 in 0..5 {
                    if c1 == c0 {
                        continue;
                    }
                    for f1 in 0..4 {
                        if face_key(&builder.cells[c1].v, f1) == key0 {
                            builder.cells[c0].n[f0] = pack(c1 as u32, f1);
                            builder.cells[c1].n[f1] = pack(c0 as u32, f0);
                            break 'search;
                        }
                    }
                }
            }
        }
        builder.mark.resize(5, 0);
        Ok((builder, seeds))
    }

    /// Inserts point `ip`. Returns `Ok(Some(v))` if it coincides with the existing vertex `v`
    /// (and was not inserted), `Ok(None)` if inserted.
    pub fn insert(&mut self, ip: u32) -> Result<Option<u32>, BuildFailure> {
        let start = match self.locate(ip)? {
            Located::Duplicate(v) => return Ok(Some(v)),
            Located::Conflict(c) => c,
        };
        self.stamp += 1;
        let inside = 2 * self.stamp;
        let outside = inside + 1;
        self.cavity.clear();
        self.boundary.clear();
        self.stack.clear();
        self.stack.push(start);
        self.cavity.push(start);
        self.mark[start as usize] = inside;
        while let Some(c) = self.stack.pop() {
            let cell = self.cells[c as usize];
            for i in 0..4 {
                let link = cell.n[i];
                let nc = link >> 2;
                let m = self.mark[nc as usize];
                if m == inside {
                    continue;
                }
                if m != outside {
                    if self.in_conflict(nc, ip) {
                        self.mark[nc as usize] = inside;
                        self.stack.push(nc);
                        self.cavity.push(nc);
                        continue;
                    }
                    self.mark[nc as usize] = outside;
                }
                let mut v = cell.v;
                v[i] = ip;
                self.boundary.push(BoundaryFace { v, face: i as u8, outside: link });
            }
        }

        // Write the new cells into the cavity's slots first, then fresh or free ones.
        self.edge_table.reset(self.boundary.len() * 3);
        let mut last_finite = NO_LINK;
        let mut paired = 0usize;
        let boundary = std::mem::take(&mut self.boundary);
        for (k, bf) in boundary.iter().enumerate() {
            let slot = if k < self.cavity.len() {
                self.cavity[k]
            } else if let Some(s) = self.free.pop() {
                s
            } else {
                if self.cells.len() >= MAX_CELLS {
                    return Err(BuildFailure::TooManyCells);
                }
                self.cells.push(Cell { v: [DEAD; 4], n: [NO_LINK; 4] });
                self.mark.push(0);
                (self.cells.len() - 1) as u32
            };
            let i = bf.face as usize;
            let mut n = [NO_LINK; 4];
            n[i] = bf.outside;
            self.cells[slot as usize] = Cell { v: bf.v, n };
            self.cells[(bf.outside >> 2) as usize].n[(bf.outside & 3) as usize] = pack(slot, i);
            if last_finite == NO_LINK && !self.cells[slot as usize].is_infinite() {
                last_finite = slot;
            }
            // The three faces through p: face j (opposite v[j], j ≠ i) contains the edge of the
            // two vertices other than v[i] and v[j]; the new cell across it shares that edge.
            for j in 0..4 {
                if j == i {
                    continue;
                }
                let (x, y) = other_two(i, j);
                let (a, b) = (bf.v[x], bf.v[y]);
                let key = if a < b { ((a as u64) << 32) | b as u64 } else { ((b as u64) << 32) | a as u64 };
                if let Some(other) = self.edge_table.take_or_insert(key, pack(slot, j)) {
                    self.cells[slot as usize].n[j] = other;
                    self.cells[(other >> 2) as usize].n[(other & 3) as usize] = pack(slot, j);
                    paired += 1;
                }
            }
        }
        for &c in &self.cavity[boundary.len().min(self.cavity.len())..] {
            self.cells[c as usize] = Cell { v: [DEAD; 4], n: [NO_LINK; 4] };
            self.free.push(c);
        }
        // A cavity star-shaped from p is a ball: each boundary edge is shared by exactly two
        // boundary faces, so the 3F faces through p pair up completely.
        let complete = 2 * paired == 3 * boundary.len();
        self.boundary = boundary;
        if last_finite == NO_LINK || !complete {
            return Err(BuildFailure::Internal);
        }
        self.last = last_finite;
        Ok(None)
    }

    /// Conflict test of cell `c` with point `ip` (module docs).
    #[inline(always)]
    fn in_conflict(&self, c: u32, ip: u32) -> bool {
        let cell = &self.cells[c as usize];
        let pts = self.points;
        let v = cell.v;
        let ghost_slot = if v[0] == GHOST {
            0
        } else if v[1] == GHOST {
            1
        } else if v[2] == GHOST {
            2
        } else if v[3] == GHOST {
            3
        } else {
            return insphere_perturbed_k(pts, v, ip, self.exact, self.original);
        };
        let mut w = v;
        w[ghost_slot] = ip;
        let o = orient3d_k(
            &pts[w[0] as usize],
            &pts[w[1] as usize],
            &pts[w[2] as usize],
            &pts[w[3] as usize],
            self.exact,
        );
        if o != 0.0 {
            return o > 0.0;
        }
        let finite = &self.cells[(cell.n[ghost_slot] >> 2) as usize];
        insphere_perturbed_k(pts, finite.v, ip, self.exact, self.original)
    }

    #[inline(always)]
    fn next_random(&mut self) -> u64 {
        // xorshift64: fixed seed, so the walk (and the whole output) is deterministic.
        let mut x = self.rng;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.rng = x;
        x
    }

    /// Remembering stochastic visibility walk (Devillers, Pion, Teillaud 2002) from `last`:
    /// cross a face whose plane strictly separates the cell from `p`, trying faces from a random
    /// start and never the face just crossed. Ends in an infinite cell (p beyond a hull face,
    /// hence in conflict) or a finite cell containing `p` in its closure (then `p` is inside its
    /// circumsphere unless it equals one of the cell's vertices).
    fn locate(&mut self, ip: u32) -> Result<Located, BuildFailure> {
        let pts = self.points;
        let p = &pts[ip as usize];
        let mut c = self.last;
        let mut prev = NO_LINK;
        let budget = 64 + 8 * self.cells.len();
        for _ in 0..budget {
            let cell = self.cells[c as usize];
            if cell.is_infinite() {
                return Ok(Located::Conflict(c));
            }
            let r = self.next_random() as usize;
            let q = [
                &pts[cell.v[0] as usize],
                &pts[cell.v[1] as usize],
                &pts[cell.v[2] as usize],
                &pts[cell.v[3] as usize],
            ];
            let mut next = NO_LINK;
            for k in 0..4 {
                let i = (r + k) & 3;
                let nc = cell.n[i] >> 2;
                if nc == prev {
                    continue;
                }
                let mut t = q;
                t[i] = p;
                if orient3d_k(t[0], t[1], t[2], t[3], self.exact) < 0.0 {
                    next = nc;
                    break;
                }
            }
            if next == NO_LINK {
                for k in 0..4 {
                    if q[k] == p {
                        return Ok(Located::Duplicate(cell.v[k]));
                    }
                }
                return Ok(Located::Conflict(c));
            }
            prev = c;
            c = next;
        }
        Err(BuildFailure::Internal)
    }
}

#[inline(always)]
fn pack(cell: u32, face: usize) -> u32 {
    (cell << 2) | face as u32
}

/// The two slots other than `i` and `j`.
#[inline(always)]
fn other_two(i: usize, j: usize) -> (usize, usize) {
    let mut out = [0usize; 2];
    let mut k = 0;
    for s in 0..4 {
        if s != i && s != j {
            out[k] = s;
            k += 1;
        }
    }
    (out[0], out[1])
}

/// Sorted vertex triple of face `f` of `v`.
fn face_key(v: &[u32; 4], f: usize) -> [u32; 3] {
    let mut k = [0u32; 3];
    let mut m = 0;
    for (s, &x) in v.iter().enumerate() {
        if s != f {
            k[m] = x;
            m += 1;
        }
    }
    k.sort_unstable();
    k
}

/// Open-addressing map from an undirected cavity-boundary edge to the first new-cell face seen
/// through it; the second sighting takes the entry out and links the two faces. Generation
/// stamps make `reset` O(1).
struct EdgeTable {
    keys: Vec<u64>,
    values: Vec<u32>,
    stamps: Vec<u32>,
    stamp: u32,
    mask: usize,
}

impl EdgeTable {
    fn new() -> Self {
        EdgeTable { keys: vec![0; 256], values: vec![0; 256], stamps: vec![0; 256], stamp: 0, mask: 255 }
    }

    /// Prepares for at most `n` entries.
    fn reset(&mut self, n: usize) {
        let need = (2 * n).next_power_of_two().max(256);
        if need > self.keys.len() {
            self.keys = vec![0; need];
            self.values = vec![0; need];
            self.stamps = vec![0; need];
            self.mask = need - 1;
            self.stamp = 0;
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.stamps.iter_mut().for_each(|s| *s = 0);
            self.stamp = 1;
        }
    }

    #[inline(always)]
    fn take_or_insert(&mut self, key: u64, value: u32) -> Option<u32> {
        let mut h = (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & self.mask;
        loop {
            if self.stamps[h] != self.stamp {
                self.stamps[h] = self.stamp;
                self.keys[h] = key;
                self.values[h] = value;
                return None;
            }
            if self.keys[h] == key {
                // Each edge has exactly two faces; leave a tombstone key that never matches.
                self.keys[h] = u64::MAX;
                return Some(self.values[h]);
            }
            h = (h + 1) & self.mask;
        }
    }
}
