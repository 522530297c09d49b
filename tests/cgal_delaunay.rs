//! CGAL Delaunay_triangulation_3 reference: its answer checked against brute-force truths
//! (empty circumspheres, positive orientation, volume of the convex hull).
#![cfg(feature = "cgal")]

use mechatlas::core::rng::SplitMix64;
use mechatlas::core::vector::{det3, sub};
use mechatlas::mesher::cgal::{delaunay3_reference, CgalError};

fn signed_volume(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
    let [a, b, c, d] = t.map(|i| p[i as usize]);
    det3(sub(b, a), sub(c, a), sub(d, a)) / 6.0
}
/// > 0 when `q` is strictly inside the circumsphere of the positively oriented tet.
fn in_sphere(p: &[[f64; 3]], t: [u32; 4], q: [f64; 3]) -> f64 {
    let rows: Vec<[f64; 4]> = t
        .iter()
        .map(|&i| {
            let d = sub(p[i as usize], q);
            [d[0], d[1], d[2], d[0] * d[0] + d[1] * d[1] + d[2] * d[2]]
        })
        .collect();
    // 4×4 determinant by cofactors along the last column.
    let minor = |skip: usize| {
        let r: Vec<[f64; 3]> = (0..4).filter(|&k| k != skip).map(|k| [rows[k][0], rows[k][1], rows[k][2]]).collect();
        det3(r[0], r[1], r[2])
    };
    let det: f64 = (0..4).map(|k| if (k + 3) % 2 == 0 { 1.0 } else { -1.0 } * rows[k][3] * minor(k)).sum();
    -det
}

#[test]
fn random_points_give_the_empty_sphere_triangulation_of_the_cube() {
    let mut s = SplitMix64::new(7);
    let mut points: Vec<[f64; 3]> = Vec::new();
    for x in [0.0, 1.0] {
        for y in [0.0, 1.0] {
            for z in [0.0, 1.0] {
                points.push([x, y, z]);
            }
        }
    }
    for _ in 0..150 {
        points.push([s.uniform(), s.uniform(), s.uniform()]);
    }
    let tets = delaunay3_reference(&points).expect("delaunay");
    assert!(tets.len() > 150);
    let mut volume = 0.0;
    for &t in &tets {
        let v = signed_volume(&points, t);
        assert!(v > 0.0, "tet {t:?} is not positively oriented ({v})");
        volume += v;
        // The predicate itself: the tet's centroid is inside its circumsphere.
        let centroid = [0, 1, 2].map(|a| t.iter().map(|&i| points[i as usize][a]).sum::<f64>() / 4.0);
        assert!(in_sphere(&points, t, centroid) > 0.0);
        assert!(t[0] < t[1] && t[0] < t[2] && t[0] < t[3] && t[1] < t[2] && t[1] < t[3], "not canonical: {t:?}");
        // Empty circumsphere, tolerance relative to the unit cube.
        for (q, &pq) in points.iter().enumerate() {
            if t.contains(&(q as u32)) {
                continue;
            }
            assert!(in_sphere(&points, t, pq) < 1e-9, "point {q} inside the circumsphere of {t:?}");
        }
    }
    // The tets tile the convex hull: the unit cube.
    assert!((volume - 1.0).abs() < 1e-9, "volume {volume}");
    assert!(tets.windows(2).all(|w| w[0] < w[1]), "sorted and unique");
}

#[test]
fn duplicates_coplanar_and_bad_input() {
    // A regular tetrahedron with a duplicated vertex: one tet, named by the smallest indices.
    let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
    let tets = delaunay3_reference(&p).unwrap();
    assert_eq!(tets.len(), 1);
    let mut sorted = tets[0];
    sorted.sort();
    assert_eq!(sorted, [0, 1, 2, 3]);
    assert!(signed_volume(&p, tets[0]) > 0.0);
    // Coplanar points have no tetrahedra; so do fewer than four points.
    let flat: Vec<[f64; 3]> = (0..10).map(|i| [i as f64, (i * i) as f64, 0.0]).collect();
    assert!(delaunay3_reference(&flat).unwrap().is_empty());
    assert!(delaunay3_reference(&[]).unwrap().is_empty());
    assert!(matches!(
        delaunay3_reference(&[[0.0, 0.0, f64::NAN]]),
        Err(CgalError::NonFinitePoint { index: 0, .. })
    ));
}

#[test]
fn grid_points_are_triangulated_identically_twice() {
    // A cubic lattice: maximally degenerate (8 co-spherical points per cube); symbolic
    // perturbation must still give a valid tiling, the same on every call.
    let mut points = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                points.push([i as f64, j as f64, k as f64]);
            }
        }
    }
    let a = delaunay3_reference(&points).unwrap();
    let b = delaunay3_reference(&points).unwrap();
    assert_eq!(a, b);
    let volume: f64 = a.iter().map(|&t| signed_volume(&points, t)).sum();
    assert!((volume - 64.0).abs() < 1e-9, "volume {volume}");
    assert!(a.iter().all(|&t| signed_volume(&points, t) > 0.0));
}
