//! The placement of the sub-voxel pass on a fixed connectivity: every vertex projected onto its
//! fit by its role (interface, junction line, box, fixed), then junction-preserving smoothing,
//! the pinning of triangles on junction edges to their branch's tangent plane, and the back-off
//! of moves that flip or collapse a triangle.

use rayon::prelude::*;

use super::fits::{InterfaceFits, LineFit, LineFits, LocalSurface, interface_fit, line_fit};
use super::sites::{Grid, MaterialWindow};
use super::{V3, axpy, dist, search_radius, vertex_materials};
use crate::core::Label;
use crate::core::vector::{cross, dot, sub};
use crate::image::LabelImage;
use crate::mesh::MultiMaterialMesh;
use crate::mesher::dw::{SubvoxelOptions, SubvoxelReport};

/// What a vertex is, for placement and smoothing.
#[derive(Debug, Clone, Copy)]
enum Role {
    /// Left where it is (junction point, or nothing to fit).
    Fixed,
    /// On one interface, with its fitted surface.
    Interface(LocalSurface),
    /// On a junction line: a point on it and its unit direction.
    Line(V3, V3),
}

/// The tangent plane of one branch of a junction line at the junction: `pair` its materials.
#[derive(Debug, Clone, Copy)]
struct Branch {
    pair: [Label; 2],
    normal: V3,
}

/// Line-only smoothing passes per interface smoothing pass.
const LINE_SMOOTHING_FACTOR: usize = 4;

/// Halvings of a vertex's move towards its fallback position before it is sent there outright,
/// when one of its triangles flips or collapses.
const BACKOFF_STEPS: u8 = 3;

/// Vertex placement and smoothing on a fixed connectivity (see the module documentation).
pub(super) fn place(
    mesh: &MultiMaterialMesh,
    image: &LabelImage,
    options: &SubvoxelOptions,
    ahead: Option<&InterfaceFits>,
    ahead_lines: Option<&LineFits>,
) -> (MultiMaterialMesh, SubvoxelReport) {
    let [sz, sy, sx] = image.spacing;
    let [nz, ny, nx] = image.shape;
    let grid = Grid { image, s: [sx, sy, sz], n: [nx, ny, nz] };
    let s_min = sx.min(sy).min(sz);
    let r = search_radius(image, options);
    let extent = [(nx - 1) as f64 * sx, (ny - 1) as f64 * sy, (nz - 1) as f64 * sz];
    let eps = 1e-9 * s_min;
    let box_sides = |p: V3| -> [i8; 3] {
        std::array::from_fn(|a| {
            if p[a] <= eps {
                -1
            } else if p[a] >= extent[a] - eps {
                1
            } else {
                0
            }
        })
    };
    let snap = |mut q: V3, sides: [i8; 3]| -> V3 {
        for a in 0..3 {
            match sides[a] {
                -1 => q[a] = -0.5 * grid.s[a],
                1 => q[a] = extent[a] + 0.5 * grid.s[a],
                _ => {}
            }
        }
        q
    };

    let x0 = mesh.vertices().to_vec();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let topo = mesh.topology();
    let nv = x0.len();

    // Vertex → materials of its triangles and its neighbours (ascending), from the triangles
    // around it; then line membership.
    let (vertex_materials, neighbours): (Vec<Vec<Label>>, Vec<Vec<u32>>) = (0..nv as u32)
        .into_par_iter()
        .map(|v| {
            let around = topo.vertex_triangles(v);
            let m = vertex_materials(topo, mats, v);
            let mut nb: Vec<u32> = around.iter().flat_map(|&t| tris[t as usize]).filter(|&w| w != v).collect();
            nb.sort_unstable();
            nb.dedup();
            (m, nb)
        })
        .unzip();
    let mut is_point = vec![false; nv];
    for p in &topo.points {
        is_point[p.vertex as usize] = true;
    }
    // Per vertex: the junction line it lies on and its neighbours along it.
    let mut line_of: Vec<Option<u32>> = vec![None; nv];
    let mut line_neighbours: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for &e in &topo.junction_edges {
        let l = topo.edge_line[e as usize];
        let [a, b] = topo.edges[e as usize];
        for (v, w) in [(a, b), (b, a)] {
            match line_of[v as usize] {
                None => line_of[v as usize] = Some(l),
                Some(m) if m != l => is_point[v as usize] = true,
                _ => {}
            }
            line_neighbours[v as usize].push(w);
        }
    }
    // A vertex whose triangles all lie in one box plane is inside a closing face.
    let mut in_box_plane = vec![true; nv];
    for tri in tris {
        let sides: [[i8; 3]; 3] = tri.map(|v| box_sides(x0[v as usize]));
        let shared = (0..3).any(|a| sides[0][a] != 0 && sides.iter().all(|s| s[a] == sides[0][a]));
        if !shared {
            for &v in tri {
                in_box_plane[v as usize] = false;
            }
        }
    }

    // Placement, in parallel: (position, role, moved kind) per vertex.
    let placed: Vec<(V3, Role, u8, Vec<Branch>)> = (0..nv)
        .into_par_iter()
        .map_init(
            || (Vec::new(), MaterialWindow::default(), Vec::new()),
            |(buf, window, pair_buf): &mut (Vec<V3>, MaterialWindow, Vec<Vec<V3>>), v| {
            let p = x0[v];
            let sides = box_sides(p);
            let on_box = sides.iter().any(|&s| s != 0);
            let materials = &vertex_materials[v];
            if on_box && (in_box_plane[v] || sides.iter().filter(|&&s| s != 0).count() >= 2) {
                return (snap(p, sides), Role::Fixed, 0, Vec::new());
            }
            // A vertex of a line of four or more materials (the 4-sector phantom's central line)
            // is placed like a triple-line vertex: its branches are the pairs with sites.
            let on_own_line = line_of[v].is_some_and(|l| topo.lines[l as usize].materials == *materials);
            // (More than 64 materials at one vertex: beyond the window's bit masks; left fixed.)
            if is_point[v]
                || materials.len() > 64
                || (materials.len() > 3 && !on_own_line)
                || (materials.len() == 3 && line_of[v].is_none())
            {
                return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
            }
            if materials.len() == 2 {
                let fit = ahead
                    .and_then(|a| a.get(image, p, materials))
                    .unwrap_or_else(|| interface_fit(&grid, window, pair_buf, p, r, materials));
                let Some((surface, q)) = fit else {
                    return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
                };
                if !(dist(q, p) <= r) {
                    return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
                }
                if on_box {
                    return (snap(q, sides), Role::Fixed, 1, Vec::new());
                }
                return (q, Role::Interface(surface), 1, Vec::new());
            }
            // Junction line: direction from the junction sites, position from the branches.
            let fitted = ahead_lines.and_then(|a| a.get(image, p, materials)).or_else(|| {
                let nb = &line_neighbours[v];
                let along_line = (nb.len() >= 2).then(|| {
                    let d = sub(x0[nb[1] as usize], x0[nb[0] as usize]);
                    let len = dot(d, d).sqrt();
                    [d[0] / len, d[1] / len, d[2] / len]
                });
                line_fit(&grid, window, buf, pair_buf, p, r, materials, along_line).ok()
            });
            let Some(LineFit { point: mut q, direction, branches, pairs }) = fitted else {
                return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
            };
            if !(dist(q, p) <= r) || !q.iter().all(|c| c.is_finite()) {
                q = p;
            }
            if on_box {
                return (snap(q, sides), Role::Fixed, 2, Vec::new());
            }
            // Tangent planes of the branches where they meet the junction.
            let tangents: Vec<Branch> =
                branches.iter().zip(&pairs).map(|(s, &pair)| { let (_, n) = s.project(q); Branch { pair, normal: n } }).collect();
            (q, Role::Line(q, direction), 2, tangents)
        },
        )
        .collect();

    let mut report = SubvoxelReport::default();
    let mut x: Vec<V3> = placed.iter().map(|p| p.0).collect();
    let roles: Vec<Role> = placed.iter().map(|p| p.1).collect();
    for (v, p) in placed.iter().enumerate() {
        if p.0 != x0[v] {
            match p.2 {
                1 => report.interface_vertices_moved += 1,
                2 => report.junction_vertices_moved += 1,
                _ => {}
            }
        }
    }
    // Where a vertex goes back to when a triangle breaks: the lattice, snapped on the box.
    let fallback: Vec<V3> = x0.iter().map(|&p| snap(p, box_sides(p))).collect();

    // Junction lines first: the lattice junction is a staircase (pairs of vertices at the same
    // level, joined by edges across the line), whose edges across the line make the angles
    // around them meaningless; sliding the line vertices along their line (1D Laplacian, 4× as
    // many passes as the interfaces get) spreads them evenly along it. Then both together.
    let line_passes = LINE_SMOOTHING_FACTOR * options.smoothing_iterations;
    // One Jacobi step of vertex `v` from the iterate `previous`.
    let smoothed = |v: usize, previous: &[V3], lines_only: bool| -> V3 {
        let mean = |nb: &[u32]| {
            let mut m = [0.0; 3];
            for &w in nb {
                for a in 0..3 {
                    m[a] += previous[w as usize][a] / nb.len() as f64;
                }
            }
            m
        };
        let target = match roles[v] {
            Role::Fixed => return previous[v],
            Role::Interface(_) if lines_only => return previous[v],
            Role::Interface(surface) => {
                let m = mean(&neighbours[v]);
                surface.project(axpy(0.5, sub(m, previous[v]), previous[v])).0
            }
            Role::Line(point, t) => {
                let nb = &line_neighbours[v];
                if nb.len() != 2 {
                    return previous[v];
                }
                let m = mean(nb);
                let goal = axpy(0.5, sub(m, previous[v]), previous[v]);
                axpy(dot(sub(goal, point), t), t, point)
            }
        };
        if dist(target, x0[v]) <= r { target } else { previous[v] }
    };
    // The line-only passes move the line vertices alone: only those are computed.
    let line_vertices: Vec<usize> = (0..nv).filter(|&v| matches!(roles[v], Role::Line(..))).collect();
    for pass in 0..line_passes + options.smoothing_iterations {
        if pass < line_passes {
            let moved: Vec<V3> = line_vertices.par_iter().map(|&v| smoothed(v, &x, true)).collect();
            for (&v, q) in line_vertices.iter().zip(moved) {
                x[v] = q;
            }
        } else {
            let previous = std::mem::take(&mut x);
            x = (0..nv).into_par_iter().map(|v| smoothed(v, &previous, false)).collect();
        }
    }

    // Pinning: the third vertex of every triangle on a junction edge goes onto the tangent plane
    // of its branch at the junction (the mean of the planes fitted at the edge's two ends), so the
    // triangle leaves the junction line along the interface's direction there — what a contact
    // angle measures — instead of along a chord of the curved interface. A vertex pinned by
    // several triangles takes the mean of its pins. Done after smoothing, on the final junction.
    let mut pin_sum: Vec<(V3, u32)> = vec![([0.0; 3], 0); nv];
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b, w) = (tri[k] as usize, tri[(k + 1) % 3] as usize, tri[(k + 2) % 3] as usize);
            if !matches!(roles[w], Role::Interface(_)) {
                continue;
            }
            let plane = |v: usize| placed[v].3.iter().find(|br| br.pair == mats[t]).copied();
            let (Some(pa), Some(pb)) = (plane(a), plane(b)) else { continue };
            if !(matches!(roles[a], Role::Line(..)) && matches!(roles[b], Role::Line(..))) {
                continue;
            }
            let sign = if dot(pa.normal, pb.normal) < 0.0 { -1.0 } else { 1.0 };
            let n = axpy(sign, pb.normal, pa.normal);
            // The plane through the junction edge itself (its final position), with the branch
            // normal made orthogonal to the edge: the triangle then leaves the edge exactly along
            // the branch's tangent direction in the edge's normal plane.
            let e = sub(x[b], x[a]);
            let elen2 = dot(e, e);
            if !(elen2 > 0.0) {
                continue;
            }
            let n = axpy(-dot(n, e) / elen2, e, n);
            let len = dot(n, n).sqrt();
            if !(len > 1e-6) {
                continue;
            }
            let n = [n[0] / len, n[1] / len, n[2] / len];
            let q = axpy(-dot(sub(x[w], x[a]), n), n, x[w]);
            let entry = &mut pin_sum[w];
            entry.0 = axpy(1.0, q, entry.0);
            entry.1 += 1;
        }
    }
    for v in 0..nv {
        let (sum, count) = pin_sum[v];
        if count == 0 {
            continue;
        }
        let q = [sum[0] / count as f64, sum[1] / count as f64, sum[2] / count as f64];
        if dist(q, x0[v]) <= r {
            x[v] = q;
            report.branch_vertices_pinned += 1;
        }
    }

    // Undo moves that flip or collapse a triangle.
    let lattice_normals: Vec<V3> = tris
        .par_iter()
        .map(|t| {
            let p = |i: usize| fallback[t[i] as usize];
            cross(sub(p(1), p(0)), sub(p(2), p(0)))
        })
        .collect();
    let mut backoff = vec![0u8; nv];
    let mut touched = vec![false; nv];
    loop {
        let bad: Vec<u32> = tris
            .par_iter()
            .zip(&lattice_normals)
            .filter_map(|(t, n0)| {
                let p = |i: usize| x[t[i] as usize];
                let n = cross(sub(p(1), p(0)), sub(p(2), p(0)));
                // Collapsed (area below 1 % of the lattice area) or turned by more than 120°.
                let (len, len0) = (dot(n, n).sqrt(), dot(*n0, *n0).sqrt());
                (len <= 0.01 * len0 || dot(n, *n0) < -0.5 * len * len0).then_some(*t)
            })
            .flatten()
            .collect();
        // Per bad triangle, only its moved interface vertices when it has any: the line
        // vertices (and so the contact angles) are kept where they were placed if possible.
        let bad = {
            let mut chosen = Vec::new();
            for t in bad.chunks(3) {
                let movable: Vec<u32> = t
                    .iter()
                    .copied()
                    .filter(|&v| matches!(roles[v as usize], Role::Interface(_)) && x[v as usize] != fallback[v as usize])
                    .collect();
                chosen.extend(if movable.is_empty() { t.to_vec() } else { movable });
            }
            chosen.sort_unstable();
            chosen.dedup();
            chosen
        };
        let mut reverted_any = false;
        for v in bad {
            let v = v as usize;
            if x[v] != fallback[v] {
                if backoff[v] < BACKOFF_STEPS {
                    x[v] = axpy(0.5, sub(fallback[v], x[v]), x[v]);
                    backoff[v] += 1;
                } else {
                    x[v] = fallback[v];
                }
                if !touched[v] {
                    report.vertices_put_back += 1;
                    touched[v] = true;
                }
                reverted_any = true;
            }
        }
        if !reverted_any {
            break;
        }
    }
    report.max_displacement = x.iter().zip(&x0).map(|(a, b)| dist(*a, *b)).fold(0.0, f64::max);
    match mesh.with_vertices(x) {
        Ok(moved) if moved.validate().is_valid() => (moved, report),
        _ => {
            report.reverted = true;
            (mesh.clone(), report)
        }
    }
}
