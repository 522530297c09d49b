//! Tests of `mechatlas::delaunay3`: validity of the tessellation checked from first principles
//! (exact orientation and in-sphere predicates from `robust`, brute force over all points,
//! analytic hull volumes), degenerate inputs, determinism, and property tests.

use std::collections::HashMap;

use mechatlas::delaunay3::{delaunay3, predicates::insphere_perturbed, DelaunayError, Tetrahedralization, HULL};
use proptest::prelude::*;
use rayon::prelude::*;
use robust::Coord3D;

fn c(p: &[f64; 3]) -> Coord3D<f64> {
    Coord3D { x: p[0], y: p[1], z: p[2] }
}

fn orient(a: &[f64; 3], b: &[f64; 3], d: &[f64; 3], e: &[f64; 3]) -> f64 {
    robust::orient3d(c(a), c(b), c(d), c(e))
}

fn tet_volume(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
    let [a, b, cc, d] = t.map(|i| p[i as usize]);
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [cc[0] - a[0], cc[1] - a[1], cc[2] - a[2]];
    let w = [d[0] - a[0], d[1] - a[1], d[2] - a[2]];
    let det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
        + u[2] * (v[0] * w[1] - v[1] * w[0]);
    det.abs() / 6.0
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = Rng(seed);
    (0..n).map(|_| [r.next(), r.next(), r.next()]).collect()
}

fn lattice(m: usize, spacing: [f64; 3]) -> Vec<[f64; 3]> {
    let mut v = Vec::with_capacity(m * m * m);
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                v.push([k as f64 * spacing[0], j as f64 * spacing[1], i as f64 * spacing[2]]);
            }
        }
    }
    v
}

/// Which empty-sphere check to run.
#[derive(Clone, Copy, PartialEq)]
enum SphereCheck {
    /// Every point against every tetrahedron.
    BruteForce,
    /// Only points within the floating-point circumsphere's bounding box (with a generous margin),
    /// found from a list sorted by x; the test on them is exact.
    Pruned,
}

/// Checks that `t` is a valid Delaunay tessellation of `p`, from first principles, and returns
/// its total volume. Asserts:
/// - every tetrahedron has 4 distinct vertices and exact orient3d > 0;
/// - neighbour links are symmetric, name the same face, and put the two apices on opposite sides;
/// - every face is shared by two tetrahedra (linked) or by one (then marked HULL);
/// - the hull is a closed, consistently wound surface with no input point beyond any hull face
///   (so the union of the tetrahedra is convex and holds all points);
/// - Euler characteristic V − E + F − T = 1 (a 3-ball);
/// - every input point is a vertex or a reported duplicate of one with equal coordinates;
/// - no input point lies strictly inside any circumsphere (exact), and the tie-break is locally
///   consistent: across each interior face the apex is outside the perturbed sphere.
fn validate(p: &[[f64; 3]], t: &Tetrahedralization, check: SphereCheck) -> f64 {
    let n = p.len();
    assert_eq!(t.num_points, n);
    assert_eq!(t.tets.len(), t.neighbors.len());
    let mut used = vec![false; n];
    for (ti, tet) in t.tets.iter().enumerate() {
        for k in 0..4 {
            assert!((tet[k] as usize) < n);
            used[tet[k] as usize] = true;
            for l in 0..k {
                assert_ne!(tet[k], tet[l], "tet {ti} repeats a vertex");
            }
        }
        let o = orient(&p[tet[0] as usize], &p[tet[1] as usize], &p[tet[2] as usize], &p[tet[3] as usize]);
        assert!(o > 0.0, "tet {ti} {tet:?} has orient3d {o}");
    }
    // Face pairing.
    let mut faces: HashMap<[u32; 3], Vec<(usize, usize)>> = HashMap::new();
    for (ti, tet) in t.tets.iter().enumerate() {
        for i in 0..4 {
            let mut f: Vec<u32> = (0..4).filter(|&k| k != i).map(|k| tet[k]).collect();
            f.sort_unstable();
            faces.entry([f[0], f[1], f[2]]).or_default().push((ti, i));
        }
    }
    let mut hull_count = 0;
    for (f, users) in &faces {
        match users.as_slice() {
            [(ti, i)] => {
                assert_eq!(t.neighbors[*ti][*i], HULL, "unpaired face {f:?} not marked HULL");
                hull_count += 1;
            }
            [(ta, ia), (tb, ib)] => {
                assert_eq!(t.neighbors[*ta][*ia] as usize, *tb);
                assert_eq!(t.neighbors[*tb][*ib] as usize, *ta);
                let face = t.face(*ta, *ia);
                let apex_b = p[t.tets[*tb][*ib] as usize];
                let fp = face.map(|v| p[v as usize]);
                assert!(orient(&fp[0], &fp[1], &fp[2], &apex_b) < 0.0, "apices on the same side of {f:?}");
                // Local perturbed Delaunay condition.
                assert!(!insphere_perturbed(p, t.tets[*ta], t.tets[*tb][*ib]));
                assert!(!insphere_perturbed(p, t.tets[*tb], t.tets[*ta][*ia]));
            }
            other => panic!("face {f:?} shared by {} tetrahedra", other.len()),
        }
    }
    // Hull: closed, consistently wound, convex.
    let hull: Vec<[u32; 3]> = t.hull_faces().map(|(_, f)| f).collect();
    assert_eq!(hull.len(), hull_count);
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for f in &hull {
        for k in 0..3 {
            *directed.entry((f[k], f[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &m) in &directed {
        assert_eq!(m, 1, "hull edge {a}-{b} used twice in one direction");
        assert_eq!(directed.get(&(b, a)), Some(&1), "hull edge {a}-{b} not closed");
    }
    hull.par_iter().for_each(|f| {
        let fp = f.map(|v| p[v as usize]);
        for q in p {
            assert!(orient(&fp[0], &fp[1], &fp[2], q) >= 0.0, "point {q:?} beyond hull face {f:?}");
        }
    });
    // Interior faces iterator agrees with the links.
    let interior: Vec<(u32, u32, [u32; 3])> = t.interior_faces().collect();
    assert_eq!(interior.len() + hull_count, faces.len());
    for (a, b, f) in &interior {
        assert!(a < b);
        let apex_a = t.tets[*a as usize].iter().find(|v| !f.contains(v)).copied().unwrap();
        let fp = f.map(|v| p[v as usize]);
        assert!(orient(&fp[0], &fp[1], &fp[2], &p[apex_a as usize]) > 0.0, "face not wound from a into b");
        assert!(t.tets[*b as usize].iter().filter(|v| f.contains(v)).count() == 3);
    }
    // Euler characteristic of a 3-ball.
    let mut edges = std::collections::HashSet::new();
    for tet in &t.tets {
        for k in 0..4 {
            for l in k + 1..4 {
                edges.insert((tet[k].min(tet[l]), tet[k].max(tet[l])));
            }
        }
    }
    let vertices = used.iter().filter(|&&u| u).count() as i64;
    assert_eq!(vertices - edges.len() as i64 + faces.len() as i64 - t.tets.len() as i64, 1, "Euler characteristic");
    // Every point is a vertex or a merged duplicate.
    let mut dup_of = vec![None; n];
    for &(d, k) in &t.duplicates {
        assert_eq!(p[d as usize], p[k as usize]);
        assert!(used[k as usize] && !used[d as usize]);
        dup_of[d as usize] = Some(k);
    }
    for i in 0..n {
        assert!(used[i] ^ dup_of[i].is_some(), "point {i} neither a vertex nor a duplicate");
    }
    // Empty circumspheres.
    empty_spheres(p, t, check);
    t.tets.iter().map(|&tet| tet_volume(p, tet)).sum()
}

fn empty_spheres(p: &[[f64; 3]], t: &Tetrahedralization, check: SphereCheck) {
    let mut by_x: Vec<u32> = (0..p.len() as u32).collect();
    by_x.sort_by(|&a, &b| p[a as usize][0].total_cmp(&p[b as usize][0]));
    let xs: Vec<f64> = by_x.iter().map(|&i| p[i as usize][0]).collect();
    t.tets.par_iter().enumerate().for_each(|(ti, tet)| {
        let q = tet.map(|v| p[v as usize]);
        let candidates: Box<dyn Iterator<Item = u32>> = match check {
            SphereCheck::BruteForce => Box::new(0..p.len() as u32),
            SphereCheck::Pruned => {
                let (centre, r) = circumsphere(&q);
                let margin = 1e-6 * (r + centre.iter().map(|x| x.abs()).sum::<f64>()) + 1e-9;
                let lo = xs.partition_point(|&x| x < centre[0] - r - margin);
                let hi = xs.partition_point(|&x| x <= centre[0] + r + margin);
                Box::new(by_x[lo..hi].iter().copied().filter(move |&i| {
                    let d: f64 = (0..3).map(|k| (p[i as usize][k] - centre[k]).powi(2)).sum();
                    d.sqrt() <= r + margin
                }))
            }
        };
        for i in candidates {
            if tet.contains(&i) {
                continue;
            }
            let s = robust::insphere(c(&q[0]), c(&q[1]), c(&q[2]), c(&q[3]), c(&p[i as usize]));
            assert!(s <= 0.0, "point {i} strictly inside circumsphere of tet {ti} {tet:?}");
        }
    });
}

/// Floating-point circumcentre and radius (for pruning only).
fn circumsphere(q: &[[f64; 3]; 4]) -> ([f64; 3], f64) {
    let a = q[0];
    let r: Vec<[f64; 3]> = (1..4).map(|k| [q[k][0] - a[0], q[k][1] - a[1], q[k][2] - a[2]]).collect();
    let rhs: Vec<f64> = r.iter().map(|v| 0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])).collect();
    let m = nalgebra::Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]);
    let x = m.lu().solve(&nalgebra::Vector3::new(rhs[0], rhs[1], rhs[2])).expect("non-flat tet");
    let centre = [a[0] + x[0], a[1] + x[1], a[2] + x[2]];
    (centre, x.norm())
}

fn unit_cube_corners() -> Vec<[f64; 3]> {
    (0..8).map(|b| [(b & 1) as f64, ((b >> 1) & 1) as f64, ((b >> 2) & 1) as f64]).collect()
}

#[test]
fn random_points_are_delaunay_brute_force() {
    for (n, seed) in [(5, 1), (50, 2), (500, 3), (3000, 4)] {
        let p = random_points(n, seed);
        let t = delaunay3(&p).unwrap();
        validate(&p, &t, SphereCheck::BruteForce);
        assert!(t.duplicates.is_empty());
    }
}

#[test]
fn random_points_with_cube_corners_fill_the_cube() {
    let mut p = random_points(2000, 9);
    p.extend(unit_cube_corners());
    let t = delaunay3(&p).unwrap();
    let vol = validate(&p, &t, SphereCheck::BruteForce);
    assert!((vol - 1.0).abs() < 1e-12, "volume {vol}");
}

#[test]
fn lattice_10_is_valid_and_fills_the_box() {
    let p = lattice(10, [1.0; 3]);
    let t = delaunay3(&p).unwrap();
    let vol = validate(&p, &t, SphereCheck::BruteForce);
    assert!((vol - 729.0).abs() < 1e-9, "volume {vol}");
}

#[test]
fn lattice_20_is_valid_and_fills_the_box() {
    let p = lattice(20, [1.0; 3]);
    let t = delaunay3(&p).unwrap();
    let vol = validate(&p, &t, SphereCheck::Pruned);
    assert!((vol - 19f64.powi(3)).abs() < 1e-12 * vol, "volume {vol}");
}

/// An anisotropic dyadic spacing keeps the degeneracies exact (cospherical sets of 8 box corners
/// and coplanar layers); a non-dyadic one makes them nearly, not exactly, degenerate.
#[test]
fn anisotropic_lattices() {
    for spacing in [[0.25, 0.5, 2.0], [0.1, 0.3, 0.7]] {
        let p = lattice(9, spacing);
        let t = delaunay3(&p).unwrap();
        let vol = validate(&p, &t, SphereCheck::Pruned);
        let expect = 8f64.powi(3) * spacing.iter().product::<f64>();
        assert!((vol - expect).abs() < 1e-9 * expect, "volume {vol} vs {expect}");
    }
}

/// All integer points on the sphere x² + y² + z² = 25 (cospherical) plus the centre.
#[test]
fn cospherical_points() {
    let mut p = Vec::new();
    for x in -5i32..=5 {
        for y in -5i32..=5 {
            for z in -5i32..=5 {
                if x * x + y * y + z * z == 25 {
                    p.push([x as f64, y as f64, z as f64]);
                }
            }
        }
    }
    let on_sphere = p.len();
    assert!(on_sphere > 20);
    let t = delaunay3(&p).unwrap();
    validate(&p, &t, SphereCheck::BruteForce);
    p.push([0.0; 3]);
    let t = delaunay3(&p).unwrap();
    validate(&p, &t, SphereCheck::BruteForce);
    // With the centre, every tetrahedron is a cone from it over a hull triangle.
    assert!(t.tets.iter().all(|tet| tet.contains(&(on_sphere as u32))));
}

/// Hull facets holding many coplanar points: a planar 15×15 grid under one apex (a pyramid), and
/// two parallel 8×8 grid layers (a slab).
#[test]
fn coplanar_hull_facets() {
    let mut p: Vec<[f64; 3]> = (0..225).map(|i| [(i % 15) as f64, (i / 15) as f64, 0.0]).collect();
    p.push([7.0, 7.0, 5.0]);
    let t = delaunay3(&p).unwrap();
    let vol = validate(&p, &t, SphereCheck::BruteForce);
    assert!((vol - 14.0 * 14.0 * 5.0 / 3.0).abs() < 1e-9, "pyramid volume {vol}");
    assert!(t.tets.iter().all(|tet| tet.contains(&225)), "every tet is a cone from the apex");

    let p: Vec<[f64; 3]> = (0..128).map(|i| [(i % 8) as f64, ((i / 8) % 8) as f64, (i / 64) as f64 * 3.0]).collect();
    let t = delaunay3(&p).unwrap();
    let vol = validate(&p, &t, SphereCheck::BruteForce);
    assert!((vol - 7.0 * 7.0 * 3.0).abs() < 1e-9, "slab volume {vol}");
}

/// Nearly degenerate floating-point input: random points on a sphere (every circumsphere of four
/// is nearly the same sphere), and a lattice far from the origin with a non-dyadic spacing
/// (large common offsets, tiny relative differences).
#[test]
fn nearly_degenerate_floating_point_input() {
    let mut r = Rng(31);
    let sphere: Vec<[f64; 3]> = (0..400)
        .map(|_| {
            let (u, v) = (2.0 * r.next() - 1.0, std::f64::consts::TAU * r.next());
            let s = (1.0 - u * u).sqrt();
            [s * v.cos(), s * v.sin(), u]
        })
        .collect();
    let t = delaunay3(&sphere).unwrap();
    validate(&sphere, &t, SphereCheck::BruteForce);

    let far: Vec<[f64; 3]> = lattice(8, [0.1, 0.3, 0.7]).into_iter().map(|q| [q[0] + 1e6, q[1] - 3e5, q[2] + 123.456]).collect();
    let t = delaunay3(&far).unwrap();
    let vol = validate(&far, &t, SphereCheck::BruteForce);
    let expect = 7f64.powi(3) * 0.1 * 0.3 * 0.7;
    assert!((vol - expect).abs() < 1e-6 * expect, "volume {vol} vs {expect}");

    // A point 1e-300 away from a lattice corner: no common fixed-point scale exists, so this
    // runs on the adaptive predicates, with a near-duplicate pair.
    let mut near: Vec<[f64; 3]> = lattice(6, [0.1, 0.3, 0.7]);
    near.push([1e-300, 0.0, 0.0]);
    near.push([0.2, 0.3 + 1e-15, 0.7]);
    let t = delaunay3(&near).unwrap();
    let vol = validate(&near, &t, SphereCheck::BruteForce);
    let expect = 5f64.powi(3) * 0.1 * 0.3 * 0.7;
    assert!((vol - expect).abs() < 1e-9 * expect, "volume {vol} vs {expect}");
}

#[test]
fn coplanar_input_is_an_error() {
    let p: Vec<[f64; 3]> = (0..50).map(|i| [(i % 7) as f64, (i / 7) as f64, 3.0]).collect();
    assert_eq!(delaunay3(&p), Err(DelaunayError::Coplanar { distinct: 50 }));
    // A tilted plane: z = x + 2y, exactly representable.
    let p: Vec<[f64; 3]> = (0..40).map(|i| {
        let (x, y) = ((i % 5) as f64, (i / 5) as f64);
        [x, y, x + 2.0 * y]
    }).collect();
    assert_eq!(delaunay3(&p), Err(DelaunayError::Coplanar { distinct: 40 }));
    // Collinear points are coplanar too.
    let p: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, 2.0 * i as f64, -(i as f64)]).collect();
    assert_eq!(delaunay3(&p), Err(DelaunayError::Coplanar { distinct: 10 }));
}

#[test]
fn too_few_points_is_an_error() {
    assert_eq!(delaunay3(&[]), Err(DelaunayError::TooFewPoints { distinct: 0 }));
    let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert_eq!(delaunay3(&p), Err(DelaunayError::TooFewPoints { distinct: 3 }));
    // Five points, three distinct.
    let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
    assert_eq!(delaunay3(&p), Err(DelaunayError::TooFewPoints { distinct: 3 }));
}

#[test]
fn non_finite_is_an_error() {
    let mut p = random_points(10, 5);
    p[7][1] = f64::NAN;
    assert!(matches!(delaunay3(&p), Err(DelaunayError::NonFinite { index: 7, .. })));
    p[7][1] = 0.5;
    p[3][2] = f64::NEG_INFINITY;
    assert!(matches!(delaunay3(&p), Err(DelaunayError::NonFinite { index: 3, .. })));
    p[3][2] = -1e300;
    assert!(matches!(delaunay3(&p), Err(DelaunayError::CoordinateTooLarge { index: 3, .. })));
    // Large but accepted: one point far away (a long sliver-shaped hull), still exact.
    p[3][2] = -1e40;
    let t = delaunay3(&p).unwrap();
    validate(&p, &t, SphereCheck::BruteForce);
}

#[test]
fn four_points_give_one_tetrahedron() {
    let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let t = delaunay3(&p).unwrap();
    assert_eq!(t.tets.len(), 1);
    assert_eq!(t.neighbors[0], [HULL; 4]);
    assert_eq!(t.hull_faces().count(), 4);
    assert_eq!(t.interior_faces().count(), 0);
    assert!((validate(&p, &t, SphereCheck::BruteForce) - 1.0 / 6.0).abs() < 1e-15);
}

#[test]
fn duplicates_are_merged_and_reported() {
    let single = lattice(5, [1.0; 3]);
    let mut p = single.clone();
    // Every point again, in reverse order, plus a signed zero variant of point 0.
    p.extend(single.iter().rev().copied());
    p.push([-0.0, 0.0, -0.0]);
    let t = delaunay3(&p).unwrap();
    validate(&p, &t, SphereCheck::BruteForce);
    assert_eq!(t.duplicates.len(), single.len() + 1);
    // The first occurrence is kept, so the kept points carry the indices of `single` and the
    // (unique) perturbed Delaunay tessellation is the same set of tetrahedra.
    assert!(t.duplicates.iter().all(|&(d, k)| k < d && (k as usize) < single.len()));
    let t1 = delaunay3(&single).unwrap();
    let canon = |t: &Tetrahedralization| {
        let mut v: Vec<[u32; 4]> = t.tets.iter().map(|tet| { let mut s = *tet; s.sort(); s }).collect();
        v.sort();
        v
    };
    assert_eq!(canon(&t), canon(&t1));
    let vol: f64 = t.tets.iter().map(|&tet| tet_volume(&p, tet)).sum();
    assert!((vol - 64.0).abs() < 1e-9, "volume {vol}");
}

/// The output is a pure function of the input: same result on 1 or 2 threads, and twice in a row.
#[test]
fn deterministic_across_thread_counts() {
    let mut p = random_points(20_000, 77);
    p.extend(lattice(12, [0.1; 3]));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| delaunay3(&p).unwrap())
    };
    let a = run(1);
    let b = run(2);
    let c = run(2);
    assert_eq!(a, b);
    assert_eq!(b, c);
}

/// Random points snapped to a coarse grid: duplicates, coplanar and cospherical subsets are
/// frequent. Either an error that brute force confirms, or a valid tessellation.
fn check_small_set(p: &[[f64; 3]], with_box: bool) -> Result<(), TestCaseError> {
    match delaunay3(p) {
        Ok(t) => {
            let vol = validate(p, &t, SphereCheck::BruteForce);
            if with_box {
                prop_assert!((vol - 64.0).abs() < 1e-9, "volume {}", vol);
            }
        }
        Err(DelaunayError::TooFewPoints { distinct }) => {
            let mut d: Vec<[u64; 3]> = p.iter().map(|q| q.map(|x| (x + 0.0).to_bits())).collect();
            d.sort();
            d.dedup();
            prop_assert_eq!(d.len(), distinct);
            prop_assert!(distinct < 4);
        }
        Err(DelaunayError::Coplanar { .. }) => {
            // Brute force: every quadruple is coplanar.
            for a in 0..p.len() {
                for b in a + 1..p.len() {
                    for cc in b + 1..p.len() {
                        for d in cc + 1..p.len() {
                            prop_assert_eq!(orient(&p[a], &p[b], &p[cc], &p[d]), 0.0);
                        }
                    }
                }
            }
        }
        Err(e) => prop_assert!(false, "unexpected error {e}"),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, .. ProptestConfig::default() })]

    #[test]
    fn prop_grid_snapped_sets(raw in prop::collection::vec((0u8..5, 0u8..5, 0u8..5), 1..60)) {
        let p: Vec<[f64; 3]> = raw.iter().map(|&(x, y, z)| [x as f64, y as f64, z as f64]).collect();
        check_small_set(&p, false)?;
    }

    #[test]
    fn prop_grid_snapped_sets_in_a_box(raw in prop::collection::vec((0u8..5, 0u8..5, 0u8..5), 0..60)) {
        let mut p: Vec<[f64; 3]> = raw.iter().map(|&(x, y, z)| [x as f64, y as f64, z as f64]).collect();
        p.extend(unit_cube_corners().into_iter().map(|q| q.map(|x| 4.0 * x)));
        check_small_set(&p, true)?;
    }

    #[test]
    fn prop_flat_sets(raw in prop::collection::vec((0u8..6, 0u8..6), 1..30), axis in 0usize..3) {
        // Coplanar in a coordinate plane, or on the tilted plane z = x − y.
        let p: Vec<[f64; 3]> = raw.iter().map(|&(x, y)| {
            let (x, y) = (x as f64, y as f64);
            match axis { 0 => [x, y, 1.0], 1 => [x, 2.0, y], _ => [x, y, x - y] }
        }).collect();
        prop_assert!(delaunay3(&p).is_err());
        check_small_set(&p, false)?;
    }

    #[test]
    fn prop_random_sets(raw in prop::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0), 4..80)) {
        let p: Vec<[f64; 3]> = raw.iter().map(|&(x, y, z)| [x, y, z]).collect();
        check_small_set(&p, false)?;
    }
}

/// Against CGAL's `Delaunay_triangulation_3` (through the bridge): on generic random points the
/// Delaunay tessellation is unique, so both must give the same set of tetrahedra.
#[cfg(feature = "cgal")]
mod against_cgal {
    use super::*;
    use mechatlas::mesher::cgal::delaunay3_reference;

    fn vertex_sets(tets: &[[u32; 4]]) -> Vec<[u32; 4]> {
        let mut v: Vec<[u32; 4]> = tets.iter().map(|t| {
            let mut s = *t;
            s.sort_unstable();
            s
        }).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn same_tetrahedra_as_cgal_on_random_points() {
        for (n, seed) in [(10_000, 21), (100_000, 22)] {
            let p = random_points(n, seed);
            let ours = delaunay3(&p).unwrap();
            let cgal = delaunay3_reference(&p).unwrap();
            assert_eq!(ours.tets.len(), cgal.len(), "finite tetrahedra for {n} points");
            assert_eq!(vertex_sets(&ours.tets), vertex_sets(&cgal), "tetrahedra for {n} points");
        }
    }
}

/// The 100³ lattice (10⁶ fully degenerate points) finishes and tiles the box. Slow next to the
/// rest of the suite (several seconds plus validation), hence ignored by default:
/// `cargo test --release --test delaunay3 -- --ignored`.
#[test]
#[ignore]
fn lattice_100_finishes_and_fills_the_box() {
    let p = lattice(100, [1.0; 3]);
    let t = delaunay3(&p).unwrap();
    let mut used = vec![false; p.len()];
    for (ti, tet) in t.tets.iter().enumerate() {
        let q = tet.map(|v| p[v as usize]);
        assert!(orient(&q[0], &q[1], &q[2], &q[3]) > 0.0, "flat or inverted tet {ti}");
        tet.iter().for_each(|&v| used[v as usize] = true);
        for i in 0..4 {
            let n = t.neighbors[ti][i];
            if n != HULL {
                assert!(t.neighbors[n as usize].contains(&(ti as u32)), "asymmetric link {ti} -> {n}");
            }
        }
    }
    assert!(used.iter().all(|&u| u), "every lattice point is a vertex");
    // Exact: 6·volume of a lattice tetrahedron is an integer, so the sum of determinants is exact.
    let six_vol: f64 = t.tets.iter().map(|&tet| 6.0 * tet_volume(&p, tet)).map(f64::round).sum();
    assert_eq!(six_vol, 6.0 * 99f64.powi(3));
    // Hull: the six box faces, 2·99² triangles each.
    assert_eq!(t.hull_faces().count(), 6 * 2 * 99 * 99);
}
