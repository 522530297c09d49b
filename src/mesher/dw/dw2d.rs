//! The 2D Delaunay-watershed mesher: label image `(y, x)` → [`MultiMaterialCurves`].
//!
//! Stages (SN §A.3): boundaries and EDT → control points → Delaunay triangulation (spade
//! `bulk_load`) → dual graph of triangles weighted by the mean EDT on their shared edge
//! (`graph::edge_samples`) → seeded watershed ([`super::watershed`]) → extraction of the
//! edges between differently labelled triangles, plus the hull edges of non-exterior triangles
//! (closing cells cut by the image box), oriented per the [`MultiMaterialCurves`] convention →
//! optionally ([`DwOptions::subvoxel`], on by default) sub-pixel vertex placement
//! ([`super::subvoxel2d`]).

use std::time::Instant;

use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

use super::graph::{DualGraph, compute_weights, edge_samples, facet_weight};
use super::subvoxel2d::{SubvoxelReport, refine_2d};
use super::watershed::{place_seeds, seeded_msf};
use super::{DwError, DwOptions};
use crate::core::StageTimings;
use crate::curves::MultiMaterialCurves;
use crate::image::LabelImage;
use crate::image::edt::FieldSampler;
use crate::core::Label;

/// A control point in the triangulation, remembering its index in the control-point list.
#[derive(Debug, Clone, Copy)]
struct Site {
    position: Point2<f64>,
    id: u32,
}

impl HasPosition for Site {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.position
    }
}

/// Result of [`mesh_2d`]: the curves and what was built on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct Dw2dMesh {
    /// The multimaterial curves.
    pub curves: MultiMaterialCurves,
    /// Number of control points triangulated.
    pub control_points: usize,
    /// Number of triangles (dual-graph nodes).
    pub triangles: usize,
    /// Seed triangle of each label, `(label, triangle)`, labels ascending.
    pub seeds: Vec<(Label, u32)>,
    /// What the sub-voxel pass did (`None` when it was off).
    pub subvoxel: Option<SubvoxelReport>,
    /// Wall seconds per stage, in order.
    pub timings: StageTimings,
}

/// Meshes a 2D label image (see the module documentation). Vertices of the result are control
/// points (voxel centres, physical `(x, y)`, moved off the lattice by the sub-voxel pass when it
/// is on); unused ones are dropped, the rest keep the control points' order (by voxel index).
/// Deterministic regardless of the thread count.
///
/// Built in pixel units (spacing over the finest of `sy`, `sx`; [`super::in_voxel_units`]) and
/// scaled at the end, as [`super::mesh_3d`].
pub fn mesh_2d(image: &LabelImage, options: &DwOptions) -> Result<Dw2dMesh, DwError> {
    if image.dims != 2 {
        return Err(DwError::NotTwoDimensional { shape: image.shape });
    }
    super::meshed_in_voxel_units(image, options, mesh_2d_in_voxel_units)
}

impl super::ScaleBack for Dw2dMesh {
    fn scale_back(mut self, scale: f64) -> Result<Self, DwError> {
        let scaled: Vec<[f64; 2]> = self.curves.vertices().iter().map(|p| p.map(|c| c * scale)).collect();
        self.curves = self.curves.with_vertices(scaled).map_err(DwError::Curves)?;
        if let Some(report) = &mut self.subvoxel {
            report.max_displacement *= scale;
        }
        Ok(self)
    }
}

/// [`mesh_2d`] on an image whose finest pixel spacing is 1.
fn mesh_2d_in_voxel_units(image: &LabelImage, options: &DwOptions) -> Result<Dw2dMesh, DwError> {
    let mut timings = StageTimings::default();
    let (edt, cp, maxima, _piece_warnings) = super::control_stage(image, options, &mut timings);

    let clock = Instant::now();
    let sites: Vec<Site> =
        cp.points.iter().enumerate().map(|(n, p)| Site { position: Point2::new(p[0], p[1]), id: n as u32 }).collect();
    let tri = DelaunayTriangulation::<Site>::bulk_load(sites)
        .map_err(|e| DwError::Triangulation { message: format!("{e:?}") })?;
    if tri.num_inner_faces() == 0 {
        return Err(DwError::Degenerate { points: cp.len() });
    }
    timings.push("triangulation", clock.elapsed().as_secs_f64());

    // Dual graph: node = inner face index − 1 (spade's face 0 is the outer face).
    let clock = Instant::now();
    let num_nodes = tri.num_inner_faces();
    let mut centroids = vec![[0.0; 3]; num_nodes];
    for face in tri.inner_faces() {
        let [a, b, c] = face.positions();
        centroids[face.fix().index() - 1] = [(a.x + b.x + c.x) / 3.0, (a.y + b.y + c.y) / 3.0, 0.0];
    }
    let mut links: Vec<[u32; 2]> = Vec::new();
    let mut link_ends: Vec<[[f64; 3]; 2]> = Vec::new();
    for edge in tri.undirected_edges() {
        let d = edge.as_directed();
        if let (Some(l), Some(r)) = (d.face().as_inner(), d.rev().face().as_inner()) {
            let [p0, p1] = edge.positions();
            links.push([(l.fix().index() - 1) as u32, (r.fix().index() - 1) as u32]);
            link_ends.push([[p0.x, p0.y, 0.0], [p1.x, p1.y, 0.0]]);
        }
    }
    let pattern = edge_samples();
    let sampler = FieldSampler::new(&edt, image);
    let weights = compute_weights(links.len(), |e| facet_weight(&sampler, &link_ends[e], &pattern));
    let graph = DualGraph { num_nodes, links, weights };
    drop(link_ends);
    drop(edt); // not needed past the weights
    timings.push("dual_graph", clock.elapsed().as_secs_f64());

    let clock = Instant::now();
    let targets: Vec<(Label, [f64; 3])> = maxima.iter().map(|m| (m.label, m.position)).collect();
    let seeds = place_seeds(&centroids, |n| image.label_at(centroids[n]), &targets)
        .ok_or(DwError::TooFewSimplices { simplices: num_nodes, labels: targets.len() })?;
    let node_labels = seeded_msf(graph.num_nodes, &graph.links, &graph.weights, &seeds, 0);
    timings.push("watershed", clock.elapsed().as_secs_f64());

    // Extraction.
    let clock = Instant::now();
    let mut edges: Vec<[u32; 2]> = Vec::new();
    let mut materials: Vec<[Label; 2]> = Vec::new();
    let node_label = |f: Option<spade::handles::FaceHandle<'_, spade::handles::InnerTag, Site, (), (), ()>>| {
        f.map(|f| node_labels[f.fix().index() - 1])
    };
    for edge in tri.undirected_edges() {
        let d = edge.as_directed();
        let left = node_label(d.face().as_inner());
        let right = node_label(d.rev().face().as_inner());
        let (from, to) = (d.from().data().id, d.to().data().id);
        match (left, right) {
            (Some(a), Some(b)) if a != b => {
                edges.push([from, to]);
                materials.push([a, b]);
            }
            (Some(a), None) if a != 0 => {
                edges.push([from, to]);
                materials.push([a, 0]);
            }
            (None, Some(b)) if b != 0 => {
                edges.push([to, from]);
                materials.push([b, 0]);
            }
            _ => {}
        }
    }
    // Drop unused vertices, keeping the control-point order.
    let mut new_index = vec![u32::MAX; cp.len()];
    for e in &edges {
        for &v in e {
            new_index[v as usize] = 0;
        }
    }
    let mut vertices = Vec::new();
    for (old, slot) in new_index.iter_mut().enumerate() {
        if *slot == 0 {
            *slot = vertices.len() as u32;
            vertices.push([cp.points[old][0], cp.points[old][1]]);
        }
    }
    for e in &mut edges {
        *e = [new_index[e[0] as usize], new_index[e[1] as usize]];
    }
    let curves = MultiMaterialCurves::new(vertices, edges, materials).map_err(DwError::Curves)?;
    timings.push("extraction", clock.elapsed().as_secs_f64());

    let (curves, subvoxel) = match &options.subvoxel {
        Some(sub) => {
            let clock = Instant::now();
            let (refined, report) = refine_2d(&curves, image, sub);
            timings.push("subvoxel", clock.elapsed().as_secs_f64());
            (refined, Some(report))
        }
        None => (curves, None),
    };

    let mut seed_list: Vec<(Label, u32)> = seeds.iter().map(|&(n, l)| (l, n)).collect();
    seed_list.sort();
    Ok(Dw2dMesh { curves, control_points: cp.len(), triangles: num_nodes, seeds: seed_list, subvoxel, timings })
}
