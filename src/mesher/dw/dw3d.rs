//! The 3D Delaunay-watershed mesher: label image `(z, y, x)` → [`MultiMaterialMesh`].
//!
//! Stages (SN §A.3), each timed in [`Dw3dMesh::timings`]:
//! 1. `edt` — distance to the label boundaries ([`image::distance_to_boundaries`], anisotropic).
//! 2. `control_points` — EDT minima on boundaries, maxima inside cells, the 8 box corners
//!    ([`image::control_points`], deterministic; in 3D the junction points are thinned so that a
//!    line of four or more cells gets one column of them, not a cospherical cluster that the
//!    watershed would split into a tangle), and the EDT maximum of every label (seeds).
//! 3. `tetrahedralization` — [`delaunay3`] of the control points. With isotropic spacing the
//!    points are passed in integer voxel units `(k, j, i)` (the Delaunay tessellation is invariant
//!    under a uniform scaling, and integer input takes the fast exact path); otherwise in physical
//!    units (exact too, dyadic spacings still on the integer path). The insertion is sequential;
//!    while it runs, the other threads compute the sub-voxel stage's interface fits of the
//!    boundary points ([`InterfaceFits`]), so this stage's time includes them.
//! 4. `dual_graph` — nodes are tetrahedra, links the interior faces, each weighted by the mean
//!    trilinear EDT at the 9 barycentric points of [`triangle_samples`] (centroids of the 9
//!    sub-triangles of the face's regular 3-subdivision), in parallel, order kept.
//! 5. `watershed` — one seed per face-connected piece of every label present (exterior 0 and its
//!    cavities included; `pieces`, timed before) at the tetrahedron nearest to the piece's EDT
//!    maximum, without collisions ([`place_seeds`]); maximum-spanning-forest flood
//!    ([`seeded_msf`](super::watershed::seeded_msf), ties by link index). Every tetrahedron gets a
//!    label. Then every contact of the image (≥ 10 shared voxel faces in a patch two faces wide,
//!    [`crate::mesher::report::is_resolved_contact`]) that no link joins gets a seed pair on the
//!    link whose tetrahedra's centroids lie in its two labels, and the flood runs again
//!    ([`contact_seeds`]; up to three rounds, as a reflood can cover another contact); the
//!    sub-voxel rounds then keep these contacts.
//! 6. `extraction` — every interior face between differently labelled tetrahedra, and every hull
//!    face of a tetrahedron not labelled 0: **the outside of the convex hull (the box of voxel
//!    centres, spanned by the 8 corner points) counts as exterior 0**, so a cell cut by the image
//!    box gets a closing face there. Faces are given as `[label behind, label in front]` with the
//!    winding of [`Tetrahedralization::interior_faces`] / [`Tetrahedralization::hull_faces`]
//!    (normal from the first tetrahedron into the second / out of the hull); the mesh constructor
//!    normalises the pair. Unused control points are dropped (vertex order = control-point order,
//!    i.e. by voxel index).
//! 7. `subvoxel` (on by default, [`DwOptions::subvoxel`]) — [`super::subvoxel3d::refine_3d`].
//!
//! Deterministic: the output is a function of the image and the options only, whatever the
//! thread count (every parallel step is an order-preserving map or a sort on a total order).
//!
//! Memory: the peak is reached while the EDT is alive (stages 1–4): the labels (2 bytes per voxel
//! when every label is ≤ 65 535, see [`image::LabelData`]; else 4), the f32 EDT (4 bytes per voxel,
//! no full-volume temporaries), the tessellation with its dual graph and the interface fits made
//! ahead (≈ 170 bytes per control point, 4–6 MiB at 192³–256³). The EDT is freed before
//! the watershed. Measured with `comparisons/bench_dw_vs_dw3d.sh` (process peak RSS).

use std::time::Instant;

use rayon::prelude::*;

use super::graph::{facet_weight, triangle_samples};
use super::contacts::{contact_seeds, contacts_of};
use super::subvoxel3d::{InterfaceFits, KeptContacts, refine_3d_with_fits};
use super::watershed::{decreasing_weight_order, flood, place_seeds};
use super::{DwError, DwOptions, SubvoxelReport};
use crate::core::{StageTimings, Warning};
use crate::delaunay3::delaunay3;
use crate::image::edt::FieldSampler;
use crate::image::{ControlPointKind, LabelImage};
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;

/// Result of [`mesh_3d`]: the mesh and what was built on the way.
#[derive(Debug, Clone)]
pub struct Dw3dMesh {
    /// The multimaterial surface mesh.
    pub mesh: MultiMaterialMesh,
    /// Number of control points tessellated.
    pub control_points: usize,
    /// Number of tetrahedra (dual-graph nodes).
    pub tetrahedra: usize,
    /// Number of interior faces (dual-graph links).
    pub links: usize,
    /// Seed tetrahedron of each label, `(label, tet)`, labels ascending.
    pub seeds: Vec<(Label, u32)>,
    /// What the sub-voxel pass did (`None` when it was off).
    pub subvoxel: Option<SubvoxelReport>,
    /// Wall time per stage.
    pub timings: StageTimings,
    /// Non-fatal findings (a cell whose seed had to leave its own region, a reverted sub-voxel
    /// pass, validation warnings), in the order found.
    pub warnings: Vec<Warning>,
}

/// Meshes a 3D label image (see the module documentation). Vertices are physical
/// `(x, y, z) = (k·sx, j·sy, i·sz)`, on voxel centres unless the sub-voxel pass moves them.
///
/// Scale invariance: the mesh is built in voxel units (spacing divided by the finest spacing
/// `s_min`, anisotropy kept; [`super::in_voxel_units`]) and its vertices are multiplied by
/// `s_min` at the end, so spacings `s` and `c·s` give the same connectivity and vertices in the
/// ratio `c` (to rounding), for any representable `c`.
pub fn mesh_3d(image: &LabelImage, options: &DwOptions) -> Result<Dw3dMesh, DwError> {
    if image.dims != 3 {
        return Err(DwError::NotThreeDimensional { shape: image.shape });
    }
    let (voxel_image, scale) = super::in_voxel_units(image)?;
    let mut out = mesh_3d_in_voxel_units(&voxel_image, options)?;
    if scale != 1.0 {
        let scaled: Vec<[f64; 3]> = out.mesh.vertices().iter().map(|p| p.map(|c| c * scale)).collect();
        out.mesh = out.mesh.with_vertices(scaled).map_err(DwError::Mesh)?;
        if let Some(report) = &mut out.subvoxel {
            report.max_displacement *= scale;
        }
    }
    Ok(out)
}

/// [`mesh_3d`] on an image whose finest spacing is 1.
fn mesh_3d_in_voxel_units(image: &LabelImage, options: &DwOptions) -> Result<Dw3dMesh, DwError> {
    let mut timings = StageTimings::default();
    let (edt, cp, maxima, mut warnings) = super::control_stage(image, options, &mut timings);

    let clock = Instant::now();
    let [sz, sy, sx] = image.spacing;
    let isotropic = sz == sy && sy == sx;
    let tessellate = || {
        if isotropic {
            let voxel_units: Vec<[f64; 3]> = cp
                .voxels
                .iter()
                .map(|&v| {
                    let [i, j, k] = image.voxel(v);
                    [k as f64, j as f64, i as f64]
                })
                .collect();
            delaunay3(&voxel_units)
        } else {
            delaunay3(&cp.points)
        }
    };
    // The insertion is sequential: the other threads meanwhile fit the interfaces of the
    // boundary points for the sub-voxel stage (see `InterfaceFits`).
    let fit_ahead = || {
        options.subvoxel.as_ref().map(|sub| {
            let boundary: Vec<bool> = cp.kinds.iter().map(|&k| k == ControlPointKind::Boundary).collect();
            InterfaceFits::ahead(image, &cp.points, &cp.voxels, &boundary, sub)
        })
    };
    // And the image's contacts, for the contact seeds and the sub-voxel rounds.
    let (tess, (fits, contact_shapes)) =
        rayon::join(tessellate, || rayon::join(fit_ahead, || crate::image::adjacency::contact_shapes(image)));
    let tess = tess.map_err(|e| DwError::Tetrahedralization(e))?;
    timings.push("tetrahedralization", clock.elapsed().as_secs_f64());

    // Dual graph.
    let clock = Instant::now();
    let x = &cp.points;
    let num_nodes = tess.tets.len();
    let faces: Vec<(u32, u32, [u32; 3])> = tess.interior_faces().collect();
    let pattern = triangle_samples();
    let links: Vec<[u32; 2]> = faces.iter().map(|&(t, u, _)| [t, u]).collect();
    // The faces are sampled block by block of the image (by their first corner's voxel), so
    // that the EDT reads of nearby faces hit the cache; each weight is a function of its face
    // alone, so the order of evaluation changes no value.
    let by_block = faces_by_block(&faces, &cp.voxels, image);
    let sampler = FieldSampler::new(&edt, image);
    let weight = |n: u32| {
        let f = faces[n as usize].2;
        facet_weight(&sampler, &[x[f[0] as usize], x[f[1] as usize], x[f[2] as usize]], &pattern)
    };
    // In batches, each sampled in parallel and scattered: only one batch of weights in block
    // order is alive at a time (8 bytes per face less at the stage's peak).
    let mut weights = vec![0.0; faces.len()];
    for batch in by_block.chunks(WEIGHT_BATCH) {
        let sampled: Vec<f64> = batch.par_iter().map(|&n| weight(n)).collect();
        for (&n, w) in batch.iter().zip(sampled) {
            weights[n as usize] = w;
        }
    }
    drop(by_block);
    // The EDT (4 bytes per voxel) is not needed past the weights: freed before the watershed,
    // extraction and sub-voxel stages allocate.
    drop(edt);
    timings.push("dual_graph", clock.elapsed().as_secs_f64());

    let clock = Instant::now();
    let centroids: Vec<[f64; 3]> = tess
        .tets
        .par_iter()
        .map(|t| {
            let mut c = [0.0; 3];
            for &v in t {
                for a in 0..3 {
                    c[a] += 0.25 * x[v as usize][a];
                }
            }
            c
        })
        .collect();
    let targets: Vec<(Label, [f64; 3])> = maxima.iter().map(|m| (m.label, m.position)).collect();
    let centroid_label = |n: usize| image.label_at(centroids[n]);
    let seeds = place_seeds(&centroids, centroid_label, &targets)
        .ok_or(DwError::TooFewSimplices { simplices: num_nodes, labels: targets.len() })?;
    for &(node, label) in &seeds {
        if centroid_label(node as usize) != label {
            warnings.push(
                Warning::warning(
                    "seed_outside_label",
                    format!(
                        "label {label}: no free tetrahedron has its centroid inside the label, seeded at the nearest free one ({node}); lower --min-distance for small cells"
                    ),
                )
                .about(format!("cell {label}")),
            );
        }
    }
    // A flood, then one more with a seed pair on each image contact the first one missed
    // (`contact_seeds`): a third cell's flood can cover a small contact near a junction.
    let order = decreasing_weight_order(&weights);
    let mut node_labels = flood(num_nodes, &links, &order, &seeds, 0);
    let hull_nodes: Vec<u32> = tess.hull_faces().map(|(t, _)| t).collect();
    // A reflood can cover another small contact, so up to CONTACT_ROUNDS rounds, each adding to
    // the seeds of the last.
    // The centroids' labels, read once for every round (random access into the image).
    let centroid_labels: Vec<Label> = (0..num_nodes).into_par_iter().map(centroid_label).collect();
    let mut all = seeds.clone();
    for _ in 0..CONTACT_ROUNDS {
        let (extra, _) =
            contact_seeds(&links, &weights, &node_labels, &hull_nodes, &all, &contact_shapes, |n| centroid_labels[n]);
        if extra.is_empty() {
            break;
        }
        all.extend_from_slice(&extra);
        node_labels = flood(num_nodes, &links, &order, &all, 0);
    }
    drop(all);
    drop((centroids, centroid_labels, hull_nodes, order, links, weights));
    timings.push("watershed", clock.elapsed().as_secs_f64());

    // Extraction.
    let clock = Instant::now();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut materials: Vec<[Label; 2]> = Vec::new();
    for &(t, u, f) in &faces {
        let (a, b) = (node_labels[t as usize], node_labels[u as usize]);
        if a != b {
            triangles.push(f);
            materials.push([a, b]);
        }
    }
    drop(faces);
    for (t, f) in tess.hull_faces() {
        let a = node_labels[t as usize];
        if a != 0 {
            triangles.push(f);
            materials.push([a, 0]);
        }
    }
    let num_links = tess.neighbors.iter().flatten().filter(|&&n| n != crate::delaunay3::HULL).count() / 2;
    drop(tess);
    drop(node_labels);
    let mut new_index = vec![u32::MAX; cp.len()];
    for tri in &triangles {
        for &v in tri {
            new_index[v as usize] = 0;
        }
    }
    let mut vertices = Vec::new();
    for (old, slot) in new_index.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = vertices.len() as u32;
            vertices.push(cp.points[old]);
        }
    }
    for tri in &mut triangles {
        *tri = tri.map(|v| new_index[v as usize]);
    }
    let mesh = MultiMaterialMesh::new(vertices, triangles, materials).map_err(DwError::Mesh)?;
    timings.push("extraction", clock.elapsed().as_secs_f64());

    let (mesh, subvoxel) = match &options.subvoxel {
        Some(sub) => {
            let clock = Instant::now();
            let kept = KeptContacts::new(contacts_of(&contact_shapes));
            let (refined, report) = refine_3d_with_fits(&mesh, image, sub, fits.as_ref(), &kept);
            if report.reverted {
                warnings.push(Warning::warning(
                    "subvoxel_reverted",
                    "sub-voxel placement reverted: the moved mesh failed validation; vertices left on voxel centres",
                ));
            }
            timings.push("subvoxel", clock.elapsed().as_secs_f64());
            (refined, Some(report))
        }
        None => (mesh, None),
    };

    let mut seed_list: Vec<(Label, u32)> = seeds.iter().map(|&(n, l)| (l, n)).collect();
    seed_list.sort();
    Ok(Dw3dMesh {
        mesh,
        control_points: cp.len(),
        tetrahedra: num_nodes,
        links: num_links,
        seeds: seed_list,
        subvoxel,
        timings,
        warnings,
    })
}

/// Most refloods with contact seeds ([`contact_seeds`]) after the first flood.
const CONTACT_ROUNDS: usize = 3;

/// Faces per batch of the dual-graph sampling (512 KiB of weights in block order).
const WEIGHT_BATCH: usize = 1 << 16;

/// Edge of the cubic image blocks by which [`faces_by_block`] groups faces (voxels): 16³ f32
/// EDT values are 16 KiB.
const FACE_BLOCK: usize = 16;

/// The indices of `faces` grouped by the [`FACE_BLOCK`]³ block of their first corner's voxel
/// (`voxels[point]`), blocks in (z, y, x) order, faces in index order within a block (a counting
/// sort: linear time).
fn faces_by_block(faces: &[(u32, u32, [u32; 3])], voxels: &[usize], image: &LabelImage) -> Vec<u32> {
    let [bz, by, bx] = image.shape.map(|n| n.div_ceil(FACE_BLOCK));
    let block_of = |v: usize| {
        let [i, j, k] = image.voxel(v);
        ((i / FACE_BLOCK) * by + j / FACE_BLOCK) * bx + k / FACE_BLOCK
    };
    let keys: Vec<u32> = faces.iter().map(|&(_, _, f)| block_of(voxels[f[0] as usize]) as u32).collect();
    let mut start = vec![0u32; bz * by * bx + 1];
    for &b in &keys {
        start[b as usize + 1] += 1;
    }
    for b in 1..start.len() {
        start[b] += start[b - 1];
    }
    let mut order = vec![0u32; faces.len()];
    for (n, &b) in keys.iter().enumerate() {
        order[start[b as usize] as usize] = n as u32;
        start[b as usize] += 1;
    }
    order
}
