//! 3D Delaunay tessellation of a point set, exact and deterministic on degenerate input
//! (voxel-lattice points, massively cospherical and coplanar), for the Delaunay-watershed mesher.
//!
//! Algorithm: incremental Bowyer–Watson on flat arrays with a ghost vertex closing the hull
//! (`triangulation.rs`), insertion in BRIO rounds sorted along a Hilbert curve ([`order`]),
//! point location by a remembering stochastic walk, exact predicates with a floating-point
//! filter and symbolic perturbation of the lifting map by point index ([`predicates`]).
//!
//! The result is the Delaunay tessellation of the points with the in-sphere ties broken by the
//! perturbation `|x_i|² ↦ |x_i|² + ε^(N−i)`: every tetrahedron's open circumsphere is empty of
//! input points (exactly), no tetrahedron is flat, and among cospherical points the choice is a
//! fixed function of the coordinates and indices — so the same input always gives the same
//! output, whatever the thread count (only the key computation and sort of the insertion order
//! run in parallel, on a total order).
//!
//! Exactness: each predicate is first evaluated in `f64` with Shewchuk's a-priori error bound;
//! the cases it cannot decide go to exact arithmetic chosen once per input
//! ([`predicates::exact_mode`]): `i128` for integer coordinates (after an exact power-of-two
//! scaling, so dyadic voxel spacings qualify) spanning less than `2^24`, no filter at all when
//! they span less than 512 (plain `f64` is then exact), exact fixed-point integers ([`fixed`]:
//! 64/128-bit up to 62 bits, then 384/640/1280-bit) for other coordinates sharing a binary range
//! of at most 253 bits (e.g. lattices in physical units with a non-dyadic spacing), and
//! `robust`'s adaptive arithmetic otherwise (exact barring underflow, which only such extreme
//! ranges can cause). Coordinates must not exceed [`MAX_COORDINATE`] in magnitude.
//!
//! Speed (2-core machine, `cargo run --release --example bench_delaunay3`): about 4.5 s CPU for
//! 10⁶ random points and for the 100³ lattice, 0.6–0.7× CGAL's `Delaunay_triangulation_3` time
//! in the same run, with 0.65× its peak memory.
//!
//! Duplicates: points with equal coordinates (`-0.0 == 0.0`) are merged. The first occurrence
//! (smallest index) is kept, so the tetrahedra are those of the input without the later copies;
//! the copies are listed in [`Tetrahedralization::duplicates`] as `(dropped, kept)` and appear
//! in no tetrahedron.

pub mod fixed;
pub mod order;
pub mod predicates;
mod triangulation;

use predicates::Exact;
use triangulation::{BuildFailure, Builder, GHOST};

/// Neighbour sentinel: no tetrahedron on the other side (the face is on the convex hull).
pub const HULL: u32 = u32::MAX;

/// Outward-wound faces of a positively oriented tetrahedron: `TET_FACES[i]` lists the local
/// vertices of the face opposite vertex `i`, wound so that `(x1 − x0) × (x2 − x0)` points away
/// from vertex `i`.
pub const TET_FACES: [[usize; 3]; 4] = [[1, 3, 2], [0, 2, 3], [0, 3, 1], [0, 1, 2]];

/// Largest accepted coordinate magnitude, `2^150 ≈ 1.4·10^45`: keeps every floating-point
/// predicate evaluation (degree 5 in differences) far from overflow.
pub const MAX_COORDINATE: f64 = 1.427_247_692_705_959_9e45;

/// Largest accepted number of input points (tetrahedron links pack a cell id in 30 bits).
pub const MAX_POINTS: usize = 1 << 27;

/// Why a point set has no 3D Delaunay tessellation.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DelaunayError {
    /// An input point has a NaN or infinite coordinate.
    #[error("point {index} has a non-finite coordinate {point:?}; all coordinates must be finite")]
    NonFinite {
        /// Position of the point in the input.
        index: usize,
        /// Its coordinates `(x, y, z)`.
        point: [f64; 3],
    },
    /// Fewer than four distinct points were given.
    #[error("only {distinct} distinct points were given; a 3D Delaunay tessellation needs at least 4 that are not coplanar")]
    TooFewPoints {
        /// Number of distinct points.
        distinct: usize,
    },
    /// Every distinct point lies in one plane, so there is no tetrahedron.
    #[error("all {distinct} distinct points are coplanar (or collinear); a 3D Delaunay tessellation needs 4 points that are not coplanar")]
    Coplanar {
        /// Number of distinct points.
        distinct: usize,
    },
    /// A coordinate exceeds the range the exact predicates handle.
    #[error("point {index} has a coordinate of magnitude above {max:e} ({point:?}); scale the input into |x| ≤ {max:e}")]
    CoordinateTooLarge {
        /// Position of the point in the input.
        index: usize,
        /// Its coordinates `(x, y, z)`.
        point: [f64; 3],
        /// The largest accepted magnitude.
        max: f64,
    },
    /// More points than the `u32` vertex indices address.
    #[error("{count} points given; at most {max} are accepted")]
    TooManyPoints {
        /// Number of points given.
        count: usize,
        /// The largest accepted count.
        max: usize,
    },
    /// The tessellation outgrew the 2³⁰ tetrahedron index limit.
    #[error("the tessellation would exceed 2^30 tetrahedra (the index limit); split the input")]
    TooManyTetrahedra,
    /// A broken invariant of the builder (a bug); the input reproduces it.
    #[error("internal error of the Delaunay builder (broken invariant); please report this input")]
    Internal,
}

/// A 3D Delaunay tessellation.
///
/// Invariants: every tetrahedron has `orient3d > 0` (the `robust` convention: vertex 3 lies on
/// the side of face `(0, 1, 2)` opposite its normal); `neighbors[t][i]` is the tetrahedron
/// sharing the face opposite vertex `i` of `t`, or [`HULL`]; the relation is symmetric; the
/// tetrahedra tile the convex hull of the points.
#[derive(Debug, Clone, PartialEq)]
pub struct Tetrahedralization {
    /// Finite tetrahedra, positively oriented, as indices into the input points.
    pub tets: Vec<[u32; 4]>,
    /// `neighbors[t][i]`: the tetrahedron opposite vertex `i` of `tets[t]`, or [`HULL`].
    pub neighbors: Vec<[u32; 4]>,
    /// `(dropped, kept)`, sorted: input points equal to an earlier one (`kept < dropped`), merged.
    pub duplicates: Vec<(u32, u32)>,
    /// Number of input points.
    pub num_points: usize,
}

impl Tetrahedralization {
    /// Convex-hull faces as `(tet, face)`: `face` is the face of `tets[tet]` that lies on the
    /// hull, wound so that its normal `(x1 − x0) × (x2 − x0)` points out of the hull.
    pub fn hull_faces(&self) -> impl Iterator<Item = (u32, [u32; 3])> + '_ {
        self.neighbors.iter().enumerate().flat_map(move |(t, n)| {
            (0..4).filter(move |&i| n[i] == HULL).map(move |i| (t as u32, self.face(t, i)))
        })
    }

    /// Interior faces, each once, as `(t, u, face)` with `t < u`: `face` is shared by `tets[t]`
    /// and `tets[u]` and wound with its normal pointing from `t` into `u`.
    pub fn interior_faces(&self) -> impl Iterator<Item = (u32, u32, [u32; 3])> + '_ {
        self.neighbors.iter().enumerate().flat_map(move |(t, n)| {
            (0..4)
                .filter(move |&i| n[i] != HULL && (t as u32) < n[i])
                .map(move |i| (t as u32, n[i], self.face(t, i)))
        })
    }

    /// The face of `tets[t]` opposite local vertex `i`, wound outward from `t`.
    pub fn face(&self, t: usize, i: usize) -> [u32; 3] {
        let v = self.tets[t];
        let f = TET_FACES[i];
        [v[f[0]], v[f[1]], v[f[2]]]
    }
}

/// The Delaunay tessellation of `points` (module docs for the degenerate-case semantics).
///
/// Errors: a non-finite coordinate or one above [`MAX_COORDINATE`] in magnitude, fewer than four
/// distinct points, all points coplanar, more than [`MAX_POINTS`] points.
pub fn delaunay3(points: &[[f64; 3]]) -> Result<Tetrahedralization, DelaunayError> {
    if points.len() > MAX_POINTS {
        return Err(DelaunayError::TooManyPoints { count: points.len(), max: MAX_POINTS });
    }
    if let Some((index, p)) = points.iter().enumerate().find(|(_, p)| !p.iter().all(|x| x.is_finite())) {
        return Err(DelaunayError::NonFinite { index, point: *p });
    }
    if let Some((index, p)) = points.iter().enumerate().find(|(_, p)| p.iter().any(|x| x.abs() > MAX_COORDINATE)) {
        return Err(DelaunayError::CoordinateTooLarge { index, point: *p, max: MAX_COORDINATE });
    }
    // Integer (or dyadic, e.g. voxel-lattice) coordinates: scale exactly by a power of two to
    // integers and settle filter failures in i128 instead of adaptive expansions, or skip the
    // filter altogether when plain f64 evaluation is exact (ranges below 512). Other inputs with
    // a bounded binary exponent range (e.g. lattices in physical units) use fixed point. The
    // scaling preserves every predicate sign, hence the output. `+ 0.0` maps -0.0 to 0.0 so
    // that coordinate equality is bitwise.
    let (exact, scale) = predicates::exact_mode(points);
    let pts: Vec<[f64; 3]> = points.iter().map(|p| p.map(|x| x * scale + 0.0)).collect();
    triangulate(&pts, exact)
}

/// The tessellation of finite points (`-0.0` already mapped to `0.0`) with the given fallback.
fn triangulate(pts: &[[f64; 3]], exact: Exact) -> Result<Tetrahedralization, DelaunayError> {
    let order = order::insertion_order(pts);
    // Store the points in insertion order: consecutive insertions then touch nearby memory.
    let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pts[i as usize]).collect();
    let (mut builder, seeds) = match Builder::new(&sorted, &order, exact) {
        Ok(b) => b,
        Err(BuildFailure::Flat { .. }) => {
            let distinct = count_distinct(pts);
            return Err(if distinct >= 4 {
                DelaunayError::Coplanar { distinct }
            } else {
                DelaunayError::TooFewPoints { distinct }
            });
        }
        Err(_) => return Err(DelaunayError::Internal),
    };
    let mut duplicates = Vec::new();
    for k in 0..sorted.len() as u32 {
        if seeds.contains(&k) {
            continue;
        }
        match builder.insert(k) {
            Ok(Some(kept)) => duplicates.push((order[k as usize], order[kept as usize])),
            Ok(None) => {}
            Err(BuildFailure::TooManyCells) => return Err(DelaunayError::TooManyTetrahedra),
            Err(_) => return Err(DelaunayError::Internal),
        }
    }
    duplicates.sort_unstable();
    let cells = std::mem::take(&mut builder.cells);
    drop(builder);
    Ok(finish(cells, &order, duplicates))
}

fn count_distinct(pts: &[[f64; 3]]) -> usize {
    let mut keys: Vec<[u64; 3]> = pts.iter().map(|p| p.map(f64::to_bits)).collect();
    keys.sort_unstable();
    keys.dedup();
    keys.len()
}

/// Drops infinite and dead cells, renumbers the finite ones in slot order, and names vertices
/// by their input index (`original[i]` for stored point `i`).
fn finish(cells: Vec<triangulation::Cell>, original: &[u32], duplicates: Vec<(u32, u32)>) -> Tetrahedralization {
    let mut new_id = vec![HULL; cells.len()];
    let mut count = 0u32;
    for (c, cell) in cells.iter().enumerate() {
        if !cell.is_dead() && !cell.is_infinite() {
            new_id[c] = count;
            count += 1;
        }
    }
    let mut tets = Vec::with_capacity(count as usize);
    let mut neighbors = Vec::with_capacity(count as usize);
    for (c, cell) in cells.iter().enumerate() {
        if new_id[c] == HULL {
            continue;
        }
        debug_assert!(!cell.v.contains(&GHOST));
        tets.push(cell.v.map(|v| original[v as usize]));
        neighbors.push(cell.n.map(|link| new_id[(link >> 2) as usize]));
    }
    Tetrahedralization { tets, neighbors, duplicates, num_points: original.len() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canonical(t: &Tetrahedralization) -> Vec<[u32; 4]> {
        let mut v: Vec<[u32; 4]> = t.tets.iter().map(|x| {
            let mut s = *x;
            s.sort_unstable();
            s
        }).collect();
        v.sort_unstable();
        v
    }

    /// The i128 fallback and the adaptive one take identical decisions, so the tessellations of
    /// a (fully degenerate) lattice are the same set of tetrahedra.
    #[test]
    fn integer_and_adaptive_fallbacks_agree_on_a_lattice() {
        let mut pts = Vec::new();
        for i in 0..7 {
            for j in 0..6 {
                for k in 0..8 {
                    pts.push([k as f64 * 3.0, j as f64 * 2.0, i as f64 * 5.0]);
                }
            }
        }
        pts.push([1.0, 1.0, 1.0]);
        pts.push([1.0, 1.0, 1.0]);
        assert_eq!(predicates::integer_scale(&pts), Some(1.0));
        let a = triangulate(&pts, Exact::Adaptive).unwrap();
        let b = triangulate(&pts, Exact::Integer).unwrap();
        assert_eq!(canonical(&a), canonical(&b));
        assert_eq!(predicates::exact_mode(&pts), (Exact::SmallInteger, 1.0));
        let c = triangulate(&pts, Exact::SmallInteger).unwrap();
        assert_eq!(canonical(&a), canonical(&c));
        let d = triangulate(&pts, Exact::FixedPoint { shift: 0, bits: 8 }).unwrap();
        assert_eq!(canonical(&a), canonical(&d));
        let d = triangulate(&pts, Exact::FixedPoint { shift: 0, bits: 100 }).unwrap();
        assert_eq!(canonical(&a), canonical(&d));
    }

    /// Same for a lattice in physical units (non-dyadic spacing, nearly degenerate).
    #[test]
    fn fixed_point_and_adaptive_fallbacks_agree() {
        let pts: Vec<[f64; 3]> = (0..600).map(|i| [(i % 10) as f64 * 0.3, ((i / 10) % 6) as f64 * 0.7, (i / 60) as f64 * 0.173]).collect();
        let (mode, _) = predicates::exact_mode(&pts);
        let Exact::FixedPoint { shift, bits } = mode else { panic!("{mode:?}") };
        assert!(bits <= fixed::NARROW_BITS);
        let a = triangulate(&pts, Exact::Adaptive).unwrap();
        let b = triangulate(&pts, mode).unwrap();
        assert_eq!(canonical(&a), canonical(&b));
        let c = triangulate(&pts, Exact::FixedPoint { shift, bits: fixed::MAX_BITS }).unwrap();
        assert_eq!(canonical(&a), canonical(&c));
        assert_eq!(a.duplicates, b.duplicates);
    }

    #[test]
    fn max_coordinate_is_two_to_the_150() {
        assert_eq!(MAX_COORDINATE, 2f64.powi(150));
    }

    #[test]
    fn dyadic_lattice_is_scaled_exactly() {
        let pts: Vec<[f64; 3]> = (0..64).map(|i| [(i % 4) as f64 * 0.25, ((i / 4) % 4) as f64 * 0.5, (i / 16) as f64 * 0.125]).collect();
        assert_eq!(predicates::integer_scale(&pts), Some(8.0));
        let scaled: Vec<[f64; 3]> = pts.iter().map(|p| p.map(|x| x * 8.0)).collect();
        let t = delaunay3(&pts).unwrap();
        assert_eq!(canonical(&t), canonical(&triangulate(&scaled, Exact::Adaptive).unwrap()));
    }
}
