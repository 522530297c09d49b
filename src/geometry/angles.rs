//! Contact angles at junction edges (SN eq. 10) and their per-line averages (SN §A.4.4).
//!
//! Around a junction edge, each incident triangle is a half-plane. In the plane orthogonal to
//! the edge each half-plane has a direction; sorted by polar angle, two consecutive half-planes
//! bound one region (the material their pairs share), and the region's **interior dihedral
//! angle** θ is the polar angle between them. The θ of all regions around an edge sum to 2π.
//! This is eq. 10's `α_ab = arccos(n_ac · n_bc)` made unambiguous: arccos cannot tell θ from
//! 2π − θ, which matters whenever a region (often the medium) spans more than 180°.
//! In the SN's notation, `α_ab` (the angle facing interface ab) is θ of the third region c.

use super::vector::*;
use crate::mesh::{Label, MultiMaterialMesh};
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Region angles around one junction edge.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeAngles {
    /// Edge index into `topology().edges`.
    pub edge: u32,
    /// `(material, θ)` for each region around the edge, ascending material. Empty when the
    /// triangles around the edge do not bound one region each (a malformed neighbourhood).
    pub regions: Vec<(Label, f64)>,
}

/// Mean region angles along one junction line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineAngles {
    /// The line's materials, ascending (same order as `mean` and `length_weighted`).
    pub materials: Vec<Label>,
    /// Plain mean of θ over the line's edges, per material (SN §A.4.4). Empty when no edge of
    /// the line has a well-formed neighbourhood (`edges_used == 0`).
    pub mean: Vec<f64>,
    /// Mean of θ weighted by edge length, per material.
    pub length_weighted: Vec<f64>,
    /// Number of edges that entered the means.
    pub edges_used: usize,
}

/// Region angles around every junction edge, in the order of `topology().junction_edges`.
pub fn junction_edge_angles(mesh: &MultiMaterialMesh) -> Vec<EdgeAngles> {
    let topo = mesh.topology();
    topo.junction_edges.par_iter().map(|&e| edge_angles(mesh, e)).collect()
}

/// Region angles around edge `e` (see the module documentation).
pub fn edge_angles(mesh: &MultiMaterialMesh, e: u32) -> EdgeAngles {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let [u, v] = topo.edges[e as usize];
    let (xu, xv) = (x[u as usize], x[v as usize]);
    let axis = normalize(sub(xv, xu));
    let mut directions: Vec<(f64, u32)> = Vec::new();
    let mut e1 = [0.0; 3];
    let mut e2 = [0.0; 3];
    for (i, &t) in topo.edge_triangles(e).iter().enumerate() {
        let w = tris[t as usize].into_iter().find(|&p| p != u && p != v).unwrap_or(u);
        let d = sub(x[w as usize], xu);
        let dir = normalize(sub(d, scale(axis, dot(d, axis))));
        if i == 0 {
            e1 = dir;
            e2 = cross(axis, e1);
        }
        let phi = dot(dir, e2).atan2(dot(dir, e1)).rem_euclid(TAU);
        directions.push((phi, t));
    }
    directions.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let n = directions.len();
    let mut regions = Vec::with_capacity(n);
    for i in 0..n {
        let (phi0, t0) = directions[i];
        let (phi1, t1) = directions[(i + 1) % n];
        let theta = if i + 1 == n { TAU - phi0 + phi1 } else { phi1 - phi0 };
        let [a0, b0] = mats[t0 as usize];
        let [a1, b1] = mats[t1 as usize];
        let shared: Vec<Label> = [a0, b0].into_iter().filter(|m| *m == a1 || *m == b1).collect();
        if shared.len() != 1 {
            return EdgeAngles { edge: e, regions: Vec::new() };
        }
        regions.push((shared[0], theta));
    }
    regions.sort_by_key(|r| r.0);
    if regions.windows(2).any(|w| w[0].0 == w[1].0) {
        // A material appearing twice around an edge is not a junction of distinct regions.
        return EdgeAngles { edge: e, regions: Vec::new() };
    }
    EdgeAngles { edge: e, regions }
}

/// Per-line averages of the edge angles: plain mean and edge-length-weighted mean.
pub fn line_angles(mesh: &MultiMaterialMesh, edge_angles: &[EdgeAngles]) -> Vec<LineAngles> {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let position = |e: u32| topo.junction_edges.binary_search(&e).ok();
    topo.lines
        .par_iter()
        .map(|line| {
            let k = line.materials.len();
            let mut sum = vec![0.0; k];
            let mut wsum = vec![0.0; k];
            let mut total_w = 0.0;
            let mut used = 0usize;
            for &e in &line.edges {
                let Some(p) = position(e) else { continue };
                let ea = &edge_angles[p];
                if ea.regions.len() != k || ea.regions.iter().zip(&line.materials).any(|(r, m)| r.0 != *m) {
                    continue;
                }
                let [a, b] = topo.edges[e as usize];
                let w = norm(sub(x[a as usize], x[b as usize]));
                for (i, r) in ea.regions.iter().enumerate() {
                    sum[i] += r.1;
                    wsum[i] += w * r.1;
                }
                total_w += w;
                used += 1;
            }
            // A line with no usable edge gets empty means, never NaN.
            let (mean, length_weighted) = if used > 0 && total_w > 0.0 {
                (sum.iter().map(|s| s / used as f64).collect(), wsum.iter().map(|s| s / total_w).collect())
            } else {
                (Vec::new(), Vec::new())
            };
            LineAngles { materials: line.materials.clone(), mean, length_weighted, edges_used: used }
        })
        .collect()
}
