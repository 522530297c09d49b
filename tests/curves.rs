//! Tests of the 2D twin `MultiMaterialCurves`: topology, validation and geometry, each against an
//! independent truth (exact polygon formulas, analytic circles and arcs, prescribed angles,
//! central finite differences).

use mechatlas::curves::geometry::{self, VertexGradient};
use mechatlas::core::rng::SplitMix64;
use mechatlas::core::Label;
use mechatlas::curves::{MultiMaterialCurves, Violation};
use std::f64::consts::{PI, TAU};

/// Builds curves from polylines, each given with the material on its left and on its right.
#[derive(Default)]
struct Builder {
    vertices: Vec<[f64; 2]>,
    edges: Vec<[u32; 2]>,
    materials: Vec<[Label; 2]>,
}

impl Builder {
    fn vertex(&mut self, p: [f64; 2]) -> u32 {
        self.vertices.push(p);
        (self.vertices.len() - 1) as u32
    }
    /// Edges `path[i] → path[i+1]` with `left` on their left and `right` on their right. The
    /// right-hand normal points from left into right, so the given pair is `[left, right]`.
    fn polyline(&mut self, path: &[u32], left: Label, right: Label) {
        for w in path.windows(2) {
            self.edges.push([w[0], w[1]]);
            self.materials.push([left, right]);
        }
    }
    fn build(self) -> MultiMaterialCurves {
        MultiMaterialCurves::new(self.vertices, self.edges, self.materials).expect("valid test input")
    }
}

/// Uniform in [−1, 1): the perturbations' random numbers.
fn signed(rng: &mut SplitMix64) -> f64 {
    2.0 * rng.uniform() - 1.0
}

/// Regular n-gon of radius `r` around `centre`, rotated by `phase`, with `inside` to the left of
/// its counter-clockwise edges and `outside` to the right. Returns the builder and its vertices.
fn ngon(b: &mut Builder, n: usize, r: f64, centre: [f64; 2], phase: f64, inside: Label, outside: Label) -> Vec<u32> {
    let ids: Vec<u32> = (0..n)
        .map(|i| {
            let t = phase + TAU * i as f64 / n as f64;
            b.vertex([centre[0] + r * t.cos(), centre[1] + r * t.sin()])
        })
        .collect();
    let mut path = ids.clone();
    path.push(ids[0]);
    b.polyline(&path, inside, outside);
    ids
}

/// Cell 1 (an n-gon) alone in the exterior medium.
fn single_cell(n: usize, r: f64) -> MultiMaterialCurves {
    let mut b = Builder::default();
    ngon(&mut b, n, r, [3.0, -2.0], 0.3, 1, 0);
    b.build()
}

/// Cells around a centre vertex: rays at polar angles `theta0 + cumulative(angles)`; the region
/// between ray i and ray i+1 (counter-clockwise) is `labels[i]`; each ray is subdivided into
/// `ray_segments` edges; the outer boundary is an arc of radius `r`, `arc_steps` steps per region.
/// Returns the curves, the centre vertex, the ray-end vertices and the arc step of each region.
fn fan(
    angles_deg: &[f64],
    labels: &[Label],
    theta0: f64,
    r: f64,
    ray_segments: usize,
    arc_steps: usize,
) -> (MultiMaterialCurves, u32, Vec<u32>, Vec<f64>) {
    assert!((angles_deg.iter().sum::<f64>() - 360.0).abs() < 1e-12);
    let n = angles_deg.len();
    let centre = [0.7, -1.3];
    let mut b = Builder::default();
    let o = b.vertex(centre);
    let mut polar = vec![theta0; n];
    for i in 1..n {
        polar[i] = polar[i - 1] + angles_deg[i - 1].to_radians();
    }
    let at = |t: f64, s: f64| [centre[0] + s * t.cos(), centre[1] + s * t.sin()];
    let mut ends = Vec::new();
    let mut rays: Vec<Vec<u32>> = Vec::new();
    for &t in &polar {
        let mut path = vec![o];
        for k in 1..=ray_segments {
            path.push(b.vertex(at(t, r * k as f64 / ray_segments as f64)));
        }
        ends.push(*path.last().expect("non-empty"));
        rays.push(path);
    }
    let mut steps = vec![0.0; n];
    for i in 0..n {
        let (cell, previous) = (labels[i], labels[(i + n - 1) % n]);
        // Ray i has region i on its left (counter-clockwise side) and region i−1 on its right.
        b.polyline(&rays[i], cell, previous);
        // Arc from the end of ray i to the end of ray i+1, the region on its left, exterior right.
        steps[i] = angles_deg[i].to_radians() / arc_steps as f64;
        let mut path = vec![ends[i]];
        for k in 1..arc_steps {
            path.push(b.vertex(at(polar[i] + steps[i] * k as f64, r)));
        }
        path.push(ends[(i + 1) % n]);
        b.polyline(&path, cell, 0);
    }
    (b.build(), o, ends, steps)
}

/// Three cells 1, 2, 3 around a centre vertex (see [`fan`]).
fn three_rays(
    angles_deg: [f64; 3],
    theta0: f64,
    r: f64,
    ray_segments: usize,
    arc_steps: usize,
) -> (MultiMaterialCurves, u32, Vec<u32>, Vec<f64>) {
    fan(&angles_deg, &[1, 2, 3], theta0, r, ray_segments, arc_steps)
}

/// A symmetric 2D doublet: contact points at (0, ±h), a straight segment between them split in
/// `segment_edges` edges (cell 1 left, cell 2 right), and for each cell an arc of the circle
/// through the contact points whose tangent makes the interior angle `cell_angle` with the
/// segment, discretised in `arc_edges` equal steps. Returns the curves, the two contact vertices,
/// the circle radius and the arc's central angle.
fn doublet(
    h: f64,
    cell_angle: f64,
    segment_edges: usize,
    arc_edges: usize,
) -> (MultiMaterialCurves, [u32; 2], f64, f64) {
    // Circle of cell 1 centred at (−d, 0) through (0, ±h); the radius to (0, h) has polar angle
    // φ = π − cell_angle, the arc spans Θ = 2π − 2φ counter-clockwise from (0, h) to (0, −h).
    let phi = PI - cell_angle;
    let radius = h / phi.sin();
    let d = radius * phi.cos();
    let sweep = TAU - 2.0 * phi;
    let mut b = Builder::default();
    let top = b.vertex([0.0, h]);
    let bottom = b.vertex([0.0, -h]);
    let mut segment = vec![top];
    for k in 1..segment_edges {
        segment.push(b.vertex([0.0, h - 2.0 * h * k as f64 / segment_edges as f64]));
    }
    segment.push(bottom);
    // Going down the segment, direction (0, −1), the left side is +x: cell 2 left, cell 1 right.
    b.polyline(&segment, 2, 1);
    for (cell, mirror) in [(1 as Label, 1.0), (2 as Label, -1.0)] {
        let mut arc = vec![top];
        for k in 1..arc_edges {
            let t = phi + sweep * k as f64 / arc_edges as f64;
            arc.push(b.vertex([mirror * (-d + radius * t.cos()), radius * t.sin()]));
        }
        arc.push(bottom);
        if mirror > 0.0 {
            // Counter-clockwise around cell 1 (left side x < 0): cell 1 on the left.
            b.polyline(&arc, cell, 0);
        } else {
            // Mirrored, the arc runs clockwise around cell 2: cell 2 on the right.
            b.polyline(&arc, 0, cell);
        }
    }
    (b.build(), [top, bottom], radius, sweep)
}

fn dense(grad: &VertexGradient, nv: usize) -> Vec<[f64; 2]> {
    let mut out = vec![[0.0; 2]; nv];
    for &(v, g) in grad {
        out[v as usize] = g;
    }
    out
}

/// Central finite-difference gradient of a scalar function of the vertex positions.
fn finite_difference(curves: &MultiMaterialCurves, h: f64, f: &dyn Fn(&MultiMaterialCurves) -> f64) -> Vec<[f64; 2]> {
    let x0 = curves.vertices().to_vec();
    let mut out = vec![[0.0; 2]; x0.len()];
    for v in 0..x0.len() {
        for k in 0..2 {
            let mut plus = x0.clone();
            plus[v][k] += h;
            let mut minus = x0.clone();
            minus[v][k] -= h;
            let fp = f(&curves.with_vertices(plus).expect("finite"));
            let fm = f(&curves.with_vertices(minus).expect("finite"));
            out[v][k] = (fp - fm) / (2.0 * h);
        }
    }
    out
}

/// `max |a − b| / max |b|` over all components.
fn relative_error(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let scale = b.iter().flat_map(|g| g.iter()).fold(0.0f64, |m, c| m.max(c.abs()));
    let diff = a.iter().zip(b).flat_map(|(p, q)| [p[0] - q[0], p[1] - q[1]]).fold(0.0f64, |m, c| m.max(c.abs()));
    diff / scale
}

fn perturbed(curves: &MultiMaterialCurves, amplitude: f64, seed: u64) -> MultiMaterialCurves {
    let mut rng = SplitMix64::new(seed);
    let moved =
        curves.vertices().iter().map(|p| [p[0] + amplitude * signed(&mut rng), p[1] + amplitude * signed(&mut rng)]).collect();
    curves.with_vertices(moved).expect("finite")
}

// ---------------------------------------------------------------------------------------------
// Construction and topology

#[test]
fn constructor_normalises_pairs_and_reverses_edges() {
    let curves = MultiMaterialCurves::new(
        vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        vec![[0, 1], [1, 2], [2, 0]],
        vec![[1, 0], [1, 0], [1, 0]],
    )
    .expect("valid");
    assert_eq!(curves.materials(), &[[0, 1]; 3]);
    assert_eq!(curves.edges(), &[[1, 0], [2, 1], [0, 2]]);
    let topo = curves.topology();
    assert_eq!(topo.cells.len(), 1);
    assert_eq!(topo.cells[0].reversed, vec![true; 3]);
    assert!(curves.validate().is_valid(), "{:?}", curves.validate());
    assert!((geometry::cell_areas(&curves)[0] - 0.5).abs() < 1e-15);
}

#[test]
fn three_rays_topology() {
    let (curves, o, ends, _) = three_rays([100.0, 120.0, 140.0], 0.4, 2.0, 3, 5);
    let topo = curves.topology();
    let pairs: Vec<[Label; 2]> = topo.interfaces.iter().map(|i| i.labels).collect();
    assert_eq!(pairs, vec![[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]);
    assert_eq!(topo.labels, vec![0, 1, 2, 3]);
    assert_eq!(topo.cells.iter().map(|c| c.label).collect::<Vec<_>>(), vec![1, 2, 3]);
    // Each cell: its ray edges (2 × 3) and arc edges (5).
    for c in &topo.cells {
        assert_eq!(c.edges.len(), 11);
    }
    let mut junctions: Vec<u32> = vec![o, ends[0], ends[1], ends[2]];
    assert_eq!(ends.len(), 3);
    junctions.sort_unstable();
    assert_eq!(topo.points.iter().map(|p| p.vertex).collect::<Vec<_>>(), junctions);
    assert!(topo.points.iter().all(|p| p.is_triple() && p.edges.len() == 3));
    assert_eq!(topo.points[topo.point_index(o).expect("centre")].materials, vec![1, 2, 3]);
    // One open chain per interface, from a junction point to a junction point, along its edges.
    assert_eq!(topo.chains.len(), 6);
    for (k, chain) in topo.chains.iter().enumerate() {
        assert_eq!(chain.interface as usize, k);
        assert!(!chain.closed);
        assert_eq!(chain.vertices.len(), chain.edges.len() + 1);
        assert!(chain.reversed.iter().all(|r| !r));
        let first = chain.vertices[0];
        let last = *chain.vertices.last().expect("non-empty");
        assert!(junctions.contains(&first) && junctions.contains(&last));
        for (i, &e) in chain.edges.iter().enumerate() {
            assert_eq!(curves.edges()[e as usize], [chain.vertices[i], chain.vertices[i + 1]]);
            assert_eq!(topo.edge_chain[e as usize] as usize, k);
        }
        let expected_edges = if topo.interfaces[k].labels[0] == 0 { 5 } else { 3 };
        assert_eq!(chain.edges.len(), expected_edges);
    }
    assert!(curves.validate().is_valid(), "{:?}", curves.validate());
}

#[test]
fn closed_interface_is_one_closed_chain() {
    let curves = single_cell(12, 1.0);
    let topo = curves.topology();
    assert!(topo.points.is_empty());
    assert_eq!(topo.chains.len(), 1);
    let chain = &topo.chains[0];
    assert!(chain.closed);
    assert_eq!(chain.vertices.len(), 12);
    assert_eq!(chain.edges.len(), 12);
    assert!(chain.reversed.iter().all(|r| !r));
    for (i, &e) in chain.edges.iter().enumerate() {
        assert_eq!(curves.edges()[e as usize], [chain.vertices[i], chain.vertices[(i + 1) % 12]]);
    }
}

#[test]
fn topology_is_kept_when_vertices_move() {
    let (curves, ..) = three_rays([100.0, 120.0, 140.0], 0.0, 1.0, 2, 3);
    let before = curves.topology().clone();
    let moved = perturbed(&curves, 0.01, 7);
    assert_eq!(moved.topology(), &before);
    // Built afresh from the moved coordinates, the connectivity is the same.
    let (x, e, m) = moved.clone().into_parts();
    assert_eq!(MultiMaterialCurves::new(x, e, m).expect("valid").topology(), &before);
    assert!(curves.with_vertices(vec![[0.0; 2]]).is_err());
    assert!(curves.with_vertices(vec![[f64::NAN, 0.0]; curves.num_vertices()]).is_err());
}

#[test]
fn quadruple_point_is_a_higher_order_junction() {
    let (curves, o, ends, _) = fan(&[80.0, 100.0, 70.0, 110.0], &[1, 2, 3, 4], 0.2, 1.0, 2, 4);
    assert!(curves.validate().is_valid(), "{:?}", curves.validate());
    let topo = curves.topology();
    let centre = &topo.points[topo.point_index(o).expect("centre")];
    assert_eq!(centre.materials, vec![1, 2, 3, 4]);
    assert!(!centre.is_triple());
    assert!(ends.iter().all(|&v| topo.points[topo.point_index(v).expect("end")].is_triple()));
    let angles = &geometry::junction_angles(&curves)[topo.point_index(o).expect("centre")];
    for (label, deg) in [(1, 80.0f64), (2, 100.0), (3, 70.0), (4, 110.0)] {
        assert!((angles.angle_of(label).expect("present") - deg.to_radians()).abs() < 1e-9);
    }
}

#[test]
fn a_cell_meeting_itself_at_a_point_sums_its_sectors() {
    // Cell 1 fills two opposite quadrants (a bow tie), cells 2 and 3 the other two.
    let (curves, o, ..) = fan(&[70.0, 100.0, 80.0, 110.0], &[1, 2, 1, 3], -1.0, 1.0, 1, 3);
    let report = curves.validate();
    assert!(report.is_valid(), "{report:?}");
    assert_eq!(
        report.warnings().collect::<Vec<_>>(),
        vec![&Violation::NonManifoldCellVertex { label: 1, vertices: 1, example: o }]
    );
    let topo = curves.topology();
    let angles = &geometry::junction_angles(&curves)[topo.point_index(o).expect("centre")];
    assert_eq!(angles.sectors.len(), 4);
    assert!((angles.angle_of(1).expect("cell 1") - 150f64.to_radians()).abs() < 1e-9);
    assert!((angles.angle_of(3).expect("cell 3") - 110f64.to_radians()).abs() < 1e-9);
    assert!(angles.sectors.iter().all(|s| s.consistent));
    // Both sectors of cell 1 are bounded by interfaces [1, 2] and [1, 3], in either order.
    let i12 = topo.interface_index(1, 2).expect("i12") as u32;
    let i13 = topo.interface_index(1, 3).expect("i13") as u32;
    let first = angles.angle_between(i12, i13).expect("pair");
    assert!([70f64, 80.0].iter().any(|d| (first - d.to_radians()).abs() < 1e-9));
}

#[test]
fn inconsistent_labels_around_a_point_are_flagged() {
    // Three rays, but the middle one claims the wrong cell on its left.
    let (curves, o, ..) = three_rays([100.0, 120.0, 140.0], 0.4, 2.0, 1, 3);
    let (x, e, mut m) = curves.into_parts();
    let k = (0..e.len()).find(|&k| m[k] == [1, 2] && e[k].contains(&o)).expect("ray between cells 1 and 2");
    m[k] = [1, 3];
    let bad = MultiMaterialCurves::new(x, e, m).expect("structurally valid");
    assert!(!bad.validate().is_valid());
    let topo = bad.topology();
    let angles = &geometry::junction_angles(&bad)[topo.point_index(o).expect("centre")];
    assert!(angles.sectors.iter().any(|s| !s.consistent));
    let sum: f64 = angles.sectors.iter().map(|s| s.angle).sum();
    assert!((sum - TAU).abs() < 1e-12);
}

#[test]
fn a_pinched_interface_splits_into_chains_at_the_pinch() {
    // A figure eight: cell 1 made of two triangles touching at vertex 0, in the exterior.
    let mut b = Builder::default();
    let p: Vec<u32> =
        [[0.0, 0.0], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5], [-1.0, -0.5]].into_iter().map(|q| b.vertex(q)).collect();
    b.polyline(&[p[0], p[1], p[2], p[0]], 1, 0);
    b.polyline(&[p[0], p[3], p[4], p[0]], 1, 0);
    let curves = b.build();
    let report = curves.validate();
    assert!(report.is_valid(), "{report:?}");
    assert!(report.violations.contains(&Violation::PinchedInterfaceVertex { vertices: 1, example: 0 }));
    let topo = curves.topology();
    assert!(topo.points.is_empty(), "two materials only: not a junction point");
    assert_eq!(topo.chains.len(), 2);
    for chain in &topo.chains {
        assert!(!chain.closed);
        assert_eq!(chain.vertices.len(), 4);
        assert_eq!((chain.vertices[0], chain.vertices[3]), (0, 0));
        assert!(chain.reversed.iter().all(|r| !r));
    }
    // Curvature skips the pinch: two interior vertices per chain.
    assert_eq!(geometry::interface_curvatures(&curves)[0].vertices, 4);
    assert!((geometry::cell_areas(&curves)[0] - 1.0).abs() < 1e-15);
}

#[test]
fn constructor_rejects_bad_input_with_clear_errors() {
    use mechatlas::curves::CurvesError;
    let x = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
    assert_eq!(
        MultiMaterialCurves::new(x.clone(), vec![[0, 1]], vec![]),
        Err(CurvesError::LengthMismatch { edges: 1, materials: 0 })
    );
    assert_eq!(
        MultiMaterialCurves::new(x.clone(), vec![[0, 3]], vec![[0, 1]]),
        Err(CurvesError::IndexOutOfRange { edge: 0, index: 3, vertices: 3 })
    );
    assert_eq!(
        MultiMaterialCurves::new(x.clone(), vec![[1, 1]], vec![[0, 1]]),
        Err(CurvesError::RepeatedVertex { edge: 0, vertex: 1 })
    );
    assert_eq!(
        MultiMaterialCurves::new(x.clone(), vec![[0, 1]], vec![[2, 2]]),
        Err(CurvesError::SameMaterial { edge: 0, label: 2 })
    );
    let err = MultiMaterialCurves::new(vec![[0.0, f64::INFINITY]], vec![], vec![]).expect_err("non-finite");
    assert!(matches!(err, CurvesError::NonFiniteVertex { vertex: 0, .. }));
    assert!(err.to_string().contains("finite"));
}

// ---------------------------------------------------------------------------------------------
// Validation

#[test]
fn validation_catches_an_open_cell() {
    let mut b = Builder::default();
    ngon(&mut b, 8, 1.0, [0.0, 0.0], 0.0, 1, 0);
    b.edges.pop();
    b.materials.pop();
    let report = b.build().validate();
    assert!(!report.is_valid());
    assert_eq!(report.violations, vec![Violation::OpenCellBoundary { label: 1, vertices: 2, example: 0 }]);
}

#[test]
fn validation_catches_a_reversed_edge() {
    let mut b = Builder::default();
    ngon(&mut b, 8, 1.0, [0.0, 0.0], 0.0, 1, 2);
    // Surround cell 1 by cell 2, itself in the exterior, then flip one edge of the inner circle.
    let square: Vec<u32> =
        [[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0]].into_iter().map(|p| b.vertex(p)).collect();
    b.polyline(&[square[0], square[1], square[2], square[3], square[0]], 2, 0);
    assert!(
        MultiMaterialCurves::new(b.vertices.clone(), b.edges.clone(), b.materials.clone())
            .expect("valid")
            .validate()
            .is_valid()
    );
    b.edges[3].swap(0, 1);
    let report = b.build().validate();
    let errors: Vec<&Violation> = report.errors().collect();
    // Both cells on the flipped edge see two arrivals at one end and two departures at the other.
    assert_eq!(errors.len(), 2, "{report:?}");
    for (violation, label) in errors.into_iter().zip([1, 2]) {
        match violation {
            Violation::InconsistentOrientation { label: l, vertices, .. } => {
                assert_eq!((*l, *vertices), (label, 2));
            }
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn validation_catches_zero_length_and_duplicate_edges_and_inside_out_cells() {
    // A zero-length edge: vertex 3 moved onto vertex 2.
    let mut b = Builder::default();
    ngon(&mut b, 8, 1.0, [0.0, 0.0], 0.0, 1, 0);
    b.vertices[3] = b.vertices[2];
    let report = b.build().validate();
    assert_eq!(report.violations, vec![Violation::DegenerateEdge { edge: 2 }]);

    // A duplicated edge (also leaves cell 1 open at its two ends) — both are reported.
    let mut b = Builder::default();
    ngon(&mut b, 6, 1.0, [0.0, 0.0], 0.0, 1, 0);
    b.edges.push(b.edges[0]);
    b.materials.push(b.materials[0]);
    let report = b.build().validate();
    assert!(report.violations.contains(&Violation::DuplicateEdge { first: 0, second: 6 }), "{report:?}");
    assert!(report.violations.iter().any(|v| matches!(v, Violation::OpenCellBoundary { label: 1, vertices: 2, .. })));

    // An inside-out cell: the n-gon traversed clockwise with cell 1 claimed on the left.
    let mut b = Builder::default();
    ngon(&mut b, 6, 1.0, [0.0, 0.0], 0.0, 1, 2);
    for e in b.edges.iter_mut() {
        e.swap(0, 1);
    }
    // Cell 1 now lies outside its clockwise boundary (area −3√3/2, a regular hexagon of radius 1
    // having area 3√3/2); cell 2, the `b` side, is the hexagon itself and stays positive.
    let report = b.build().validate();
    match report.violations.as_slice() {
        [Violation::NonPositiveArea { label: 1, area }] => assert!((area + 1.5 * 3f64.sqrt()).abs() < 1e-12),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn validation_reports_every_violation_at_once() {
    let mut b = Builder::default();
    ngon(&mut b, 8, 1.0, [0.0, 0.0], 0.0, 1, 0);
    ngon(&mut b, 8, 1.0, [5.0, 0.0], 0.0, 2, 0);
    b.edges.remove(0); // opens cell 1
    b.materials.remove(0);
    // Zero-length edge 9 → 10 in cell 2 (edge 9, index 8 once edge 0 is removed).
    b.vertices[10] = b.vertices[9];
    let report = b.build().validate();
    assert_eq!(report.errors().count(), 2, "{report:?}");
    assert!(report.violations.contains(&Violation::OpenCellBoundary { label: 1, vertices: 2, example: 0 }));
    assert!(report.violations.contains(&Violation::DegenerateEdge { edge: 8 }));
}

// ---------------------------------------------------------------------------------------------
// Regular n-gons: exact polygon formulas and convergence to the circle

#[test]
fn regular_polygon_converges_to_the_circle_at_second_order() {
    let r = 1.7;
    let mut errors = Vec::new();
    for n in [16usize, 32, 64, 128] {
        let curves = single_cell(n, r);
        assert!(curves.validate().is_valid());
        let nf = n as f64;
        let s = (PI / nf).sin();
        let perimeter = geometry::interface_lengths(&curves)[0];
        let area = geometry::cell_areas(&curves)[0];
        // Exact for the inscribed polygon: perimeter 2nR sin(π/n), area ½ n R² sin(2π/n).
        assert!((perimeter - 2.0 * nf * r * s).abs() < 1e-12 * perimeter);
        assert!((area - 0.5 * nf * r * r * (TAU / nf).sin()).abs() < 1e-12 * area);
        // Curvature: a circular cell in the exterior bulges into label 0 = a, so κ = −1/R.
        let kappa = geometry::vertex_curvatures(&curves);
        assert_eq!(kappa.len(), n);
        let exact = (TAU / nf) / (2.0 * r * s);
        for k in &kappa {
            assert!((k.curvature + exact).abs() < 1e-10 * exact, "{k:?}");
        }
        let mean = geometry::interface_curvatures(&curves)[0].clone();
        assert_eq!(mean.vertices, n);
        let mean_k = mean.mean.expect("has vertices");
        assert!((mean.weighted_mean.expect("has vertices") - mean_k).abs() < 1e-12);
        errors.push([
            (perimeter - TAU * r).abs() / (TAU * r),
            (area - PI * r * r).abs() / (PI * r * r),
            (-mean_k - 1.0 / r).abs() * r,
        ]);
    }
    for w in errors.windows(2) {
        for q in 0..3 {
            let ratio = w[0][q] / w[1][q];
            assert!((3.9..4.1).contains(&ratio), "quantity {q}: error ratio {ratio} is not second order");
        }
    }
    // Leading terms: perimeter (π/n)²/6, area (2π/n)²/6, curvature (π/n)²/6 at n = 128.
    let x = PI / 128.0;
    assert!((errors[3][0] / (x * x / 6.0) - 1.0).abs() < 1e-3);
    assert!((errors[3][1] / (4.0 * x * x / 6.0) - 1.0).abs() < 1e-3);
    assert!((errors[3][2] / (x * x / 6.0) - 1.0).abs() < 1e-3);
}

#[test]
fn curvature_sign_follows_laplace() {
    // Cell 1 inside cell 2 (pair [1, 2], cell 1 = a): the interface bulges into b, κ = +1/R.
    let mut b = Builder::default();
    ngon(&mut b, 64, 2.0, [0.0, 0.0], 0.1, 1, 2);
    let square: Vec<u32> =
        [[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]].into_iter().map(|p| b.vertex(p)).collect();
    b.polyline(&[square[0], square[1], square[2], square[3], square[0]], 2, 0);
    let curves = b.build();
    assert!(curves.validate().is_valid(), "{:?}", curves.validate());
    let topo = curves.topology();
    let inner = topo.interface_index(1, 2).expect("interface");
    let k = geometry::interface_curvatures(&curves)[inner].mean.expect("vertices");
    assert!((k - 0.5).abs() < 1e-3, "{k}");
    // The square's straight sides have no interior vertices: corners turn by π/2 each.
    let outer = topo.interface_index(0, 2).expect("interface");
    let corners = geometry::interface_curvatures(&curves)[outer].clone();
    assert_eq!(corners.vertices, 4);
    // Cell 2 bulges into 0 = a: negative, total turning −2π.
    let total: f64 = geometry::vertex_curvatures(&curves)
        .iter()
        .filter(|v| v.interface as usize == outer)
        .map(|v| v.turning_angle)
        .sum();
    assert!((total + TAU).abs() < 1e-12);
    // Areas: the outer cell is the square minus the polygon.
    let areas = geometry::cell_areas(&curves);
    let polygon = 0.5 * 64.0 * 4.0 * (TAU / 64.0).sin();
    assert!((areas[0] - polygon).abs() < 1e-12);
    assert!((areas[1] - (100.0 - polygon)).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Junction angles

#[test]
fn three_rays_recover_the_prescribed_angles() {
    for (angles, theta0) in [([100.0, 120.0, 140.0], 0.4), ([60.0, 90.0, 210.0], -2.9), ([100.0, 120.0, 140.0], 3.0)] {
        let arc_steps = 6;
        let (curves, o, ends, steps) = three_rays(angles, theta0, 2.5, 3, arc_steps);
        let topo = curves.topology();
        let all = geometry::junction_angles(&curves);
        assert_eq!(all.len(), 4);
        let centre = &all[topo.point_index(o).expect("centre")];
        assert_eq!(centre.vertex, o);
        assert_eq!(centre.sectors.len(), 3);
        for (i, &deg) in angles.iter().enumerate() {
            let got = centre.angle_of((i + 1) as Label).expect("region present");
            assert!((got - deg.to_radians()).abs() < 1e-9, "region {}: {got} vs {deg}°", i + 1);
        }
        let sum: f64 = centre.sectors.iter().map(|s| s.angle).sum();
        assert!((sum - TAU).abs() < 1e-12);
        assert!(centre.sectors.iter().all(|s| s.consistent));
        // The angle between interfaces [1,2] and [2,3] is measured inside cell 2.
        let i12 = topo.interface_index(1, 2).expect("i12") as u32;
        let i23 = topo.interface_index(2, 3).expect("i23") as u32;
        assert!((centre.angle_between(i12, i23).expect("pair") - angles[1].to_radians()).abs() < 1e-9);
        // At the end of ray i, the chord to the next arc vertex makes 90° − δ/2 with the ray, for
        // both cells there; the exterior fills the rest, π + (δ_i + δ_{i−1})/2 (wider than π).
        for i in 0..3 {
            let point = &all[topo.point_index(ends[i]).expect("ray end")];
            let before = (i + 2) % 3;
            let cell_after = point.angle_of((i + 1) as Label).expect("cell after");
            let cell_before = point.angle_of((before + 1) as Label).expect("cell before");
            let exterior = point.angle_of(0).expect("exterior");
            assert!((cell_after - (PI / 2.0 - steps[i] / 2.0)).abs() < 1e-9);
            assert!((cell_before - (PI / 2.0 - steps[before] / 2.0)).abs() < 1e-9);
            assert!((exterior - (PI + (steps[i] + steps[before]) / 2.0)).abs() < 1e-9);
        }
        // Areas: each region is a fan of `arc_steps` triangles of apex angle δ from the centre.
        let areas = geometry::cell_areas(&curves);
        for i in 0..3 {
            let exact = 0.5 * 2.5 * 2.5 * arc_steps as f64 * steps[i].sin();
            assert!((areas[i] - exact).abs() < 1e-12, "region {}: {} vs {exact}", i + 1, areas[i]);
        }
        assert!(curves.validate().is_valid());
    }
}

// ---------------------------------------------------------------------------------------------
// Symmetric doublet

#[test]
fn symmetric_doublet_angles_and_areas() {
    let h = 1.3;
    for cell_angle_deg in [120.0f64, 135.0, 100.0] {
        let cell_angle = cell_angle_deg.to_radians();
        let mut previous_error = f64::INFINITY;
        let mut previous_area_error = f64::INFINITY;
        for arc_edges in [16usize, 32, 64, 128] {
            let (curves, contacts, radius, sweep) = doublet(h, cell_angle, 4, arc_edges);
            assert!(curves.validate().is_valid(), "{:?}", curves.validate());
            let topo = curves.topology();
            assert_eq!(topo.points.len(), 2);
            let step = sweep / arc_edges as f64;
            let mut max_error = 0.0f64;
            for angles in geometry::junction_angles(&curves) {
                assert!(contacts.contains(&angles.vertex));
                let a1 = angles.angle_of(1).expect("cell 1");
                let a2 = angles.angle_of(2).expect("cell 2");
                let a0 = angles.angle_of(0).expect("exterior");
                // The chord to the first arc vertex turns inward from the tangent by half a step.
                let error = (a1 - cell_angle).abs();
                assert!(error <= step / 2.0 + 1e-12, "{a1} vs {cell_angle}");
                assert!((a1 - a2).abs() < 1e-12, "symmetry");
                assert!((a0 - (TAU - 2.0 * cell_angle)).abs() <= step + 1e-12);
                max_error = max_error.max(error);
            }
            assert!(max_error < previous_error * 0.51, "angle error must halve with the arc step");
            previous_error = max_error;
            // Analytic areas: each cell is the circular segment ½ r² (Θ − sin Θ).
            let analytic = 0.5 * radius * radius * (sweep - sweep.sin());
            let areas = geometry::cell_areas(&curves);
            // The inscribed polygon's exact area: a fan of triangles from the centre plus the
            // triangle (centre, contact, contact).
            let polygon = 0.5 * radius * radius * (arc_edges as f64 * step.sin() - sweep.sin());
            for &a in &areas {
                assert!((a - polygon).abs() < 1e-12 * polygon);
            }
            let area_error = (areas[0] - analytic).abs() / analytic;
            assert!(area_error < previous_area_error / 3.9);
            assert!(area_error <= radius * radius * sweep * step * step / 12.0 / analytic);
            previous_area_error = area_error;
            // Curvature: arcs bulge into the exterior (a = 0): κ → −1/r; the segment is straight.
            let kappa = geometry::interface_curvatures(&curves);
            for (interface, k) in topo.interfaces.iter().zip(&kappa) {
                let mean = k.mean.expect("interior vertices");
                if interface.labels == [1, 2] {
                    assert_eq!(k.vertices, 3);
                    assert!(mean.abs() < 1e-12);
                } else {
                    assert_eq!(k.vertices, arc_edges - 1);
                    let exact = step / (2.0 * radius * (step / 2.0).sin());
                    assert!((mean + exact).abs() < 1e-10 * exact);
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Gradients against central finite differences

fn test_shapes() -> Vec<MultiMaterialCurves> {
    let (rays, ..) = three_rays([100.0, 120.0, 140.0], 0.4, 2.0, 3, 5);
    let (pair, ..) = doublet(1.0, 2.0, 3, 9);
    let mut nested = Builder::default();
    ngon(&mut nested, 9, 1.0, [0.2, 0.1], 0.0, 1, 2);
    ngon(&mut nested, 11, 3.0, [0.0, 0.0], 0.5, 2, 0);
    vec![perturbed(&rays, 0.05, 1), perturbed(&pair, 0.05, 2), perturbed(&nested.build(), 0.1, 3)]
}

#[test]
fn edge_length_gradients_match_finite_differences() {
    for curves in test_shapes() {
        let nv = curves.num_vertices();
        let all = geometry::edge_length_gradients(&curves);
        for (e, &edge) in curves.edges().iter().enumerate().step_by(3) {
            let [g0, g1] = all[e];
            let mut analytic = vec![[0.0; 2]; nv];
            analytic[edge[0] as usize] = g0;
            analytic[edge[1] as usize] = g1;
            let fd = finite_difference(&curves, 1e-6, &|c| geometry::edge_lengths(c)[e]);
            assert!(relative_error(&analytic, &fd) <= 1e-6);
        }
    }
}

#[test]
fn interface_length_and_cell_area_gradients_match_finite_differences() {
    for curves in test_shapes() {
        assert!(curves.validate().is_valid(), "{:?}", curves.validate());
        let nv = curves.num_vertices();
        let topo = curves.topology();
        let lengths = geometry::interface_lengths(&curves);
        let length_grads = geometry::interface_length_gradients(&curves);
        for m in 0..topo.interfaces.len() {
            assert!(length_grads[m].windows(2).all(|w| w[0].0 < w[1].0), "vertex-major, each vertex once");
            let analytic = dense(&length_grads[m], nv);
            let fd = finite_difference(&curves, 1e-6, &|c| geometry::interface_lengths(c)[m]);
            let err = relative_error(&analytic, &fd);
            assert!(err <= 1e-6, "interface {m}: {err}");
            // Euler's theorem: a length is homogeneous of degree 1, Σ x·∇𝓛 = 𝓛; and translation
            // invariant, Σ ∇𝓛 = 0.
            let euler: f64 = length_grads[m]
                .iter()
                .map(|(v, g)| {
                    let p = curves.vertices()[*v as usize];
                    p[0] * g[0] + p[1] * g[1]
                })
                .sum();
            assert!((euler - lengths[m]).abs() < 1e-12 * lengths[m].max(1.0));
        }
        let areas = geometry::cell_areas(&curves);
        let area_grads = geometry::cell_area_gradients(&curves);
        for k in 0..topo.cells.len() {
            let analytic = dense(&area_grads[k], nv);
            let fd = finite_difference(&curves, 1e-6, &|c| geometry::cell_areas(c)[k]);
            let err = relative_error(&analytic, &fd);
            assert!(err <= 1e-6, "cell {k}: {err}");
            // An area is homogeneous of degree 2: Σ x·∇A = 2A.
            let euler: f64 = area_grads[k]
                .iter()
                .map(|(v, g)| {
                    let p = curves.vertices()[*v as usize];
                    p[0] * g[0] + p[1] * g[1]
                })
                .sum();
            assert!((euler - 2.0 * areas[k]).abs() < 1e-12 * areas[k].max(1.0));
        }
    }
}

#[test]
fn gram_blocks_match_brute_force_products_of_finite_difference_gradients() {
    for curves in test_shapes() {
        let topo = curves.topology();
        let (nm, nc) = (topo.interfaces.len(), topo.cells.len());
        let mut columns: Vec<Vec<[f64; 2]>> = Vec::new();
        for m in 0..nm {
            columns.push(finite_difference(&curves, 1e-6, &|c| geometry::interface_lengths(c)[m]));
        }
        for k in 0..nc {
            columns.push(finite_difference(&curves, 1e-6, &|c| geometry::cell_areas(c)[k]));
        }
        let product = |p: usize, q: usize| -> f64 {
            columns[p].iter().zip(&columns[q]).map(|(a, b)| a[0] * b[0] + a[1] * b[1]).sum()
        };
        let gram = geometry::gram_blocks(&curves);
        assert_eq!(gram.g_gamma.shape(), (nm, nm));
        assert_eq!(gram.b_p.shape(), (nm, nc));
        assert_eq!(gram.g_p.shape(), (nc, nc));
        assert_eq!(gram.b_gamma().shape(), (nc, nm));
        let scale = (0..nm + nc).map(|p| product(p, p)).fold(0.0f64, f64::max);
        for l in 0..nm {
            for m in 0..nm {
                assert!((gram.g_gamma[(l, m)] - product(l, m)).abs() <= 1e-6 * scale);
            }
            for k in 0..nc {
                assert!((gram.b_p[(l, k)] - product(l, nm + k)).abs() <= 1e-6 * scale);
                assert_eq!(gram.b_gamma()[(k, l)], gram.b_p[(l, k)]);
            }
        }
        for n in 0..nc {
            for k in 0..nc {
                assert!((gram.g_p[(n, k)] - product(nm + n, nm + k)).abs() <= 1e-6 * scale);
            }
        }
    }
}

#[test]
fn regular_polygon_is_in_laplace_equilibrium() {
    // A regular n-gon cell in the exterior with tension γ is stationary for the Lagrangian
    // γ 𝓛 − p A exactly when p = γ · (∂𝓛/∂r)/(∂A/∂r) = γ (2n sin(π/n)) / (n R sin(2π/n)) =
    // γ / (R cos(π/n)): the variational Laplace pressure (SN eq. 33) must equal it.
    let (n, r, gamma) = (24usize, 1.5, 0.8);
    let curves = single_cell(n, r);
    let gram = geometry::gram_blocks(&curves);
    let pressure = gram.b_gamma()[(0, 0)] * gamma / gram.g_p[(0, 0)];
    let expected = gamma / (r * (PI / n as f64).cos());
    assert!((pressure - expected).abs() < 1e-12 * expected, "{pressure} vs {expected}");
}
