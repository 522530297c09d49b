//! Discrete geometry of multimaterial curves, the 2D twin of SN §A.4: edge and interface lengths
//! (eq. 8–9), cell areas by the shoelace formula (2D analogue of eq. 6–7), the interior angle of
//! every region at each junction point (2D analogue of eq. 10), the turning-angle curvature per
//! vertex and per interface, and the Gram blocks of SN §B.4.3 with lengths in place of areas and
//! areas in place of volumes.
//!
//! Conventions: gradients are sparse, vertex-major lists `(vertex, ∂/∂(x, y))` sorted by vertex
//! with each vertex once ([`VertexGradient`]). Curvature is **positive when the interface bulges
//! into `b`** (its centre of curvature lies on the `a` side), so that the 2D Laplace law reads
//! `p_a − p_b = γ_ab κ_ab`. A circular cell `k` in the exterior medium (`[0, k]`, so `k` is the
//! `b` side) therefore has κ = −1/R, and the interface `[k, m]` around a cell `k` inside `m` has
//! κ = +1/R.
//!
//! Everything is a pure function of the curves; loops over cells and interfaces run with rayon
//! and collect in order, so results do not depend on the thread count.

use super::topology::{Cell, InterfaceChain};
use crate::core::Label;
use super::MultiMaterialCurves;
use nalgebra::DMatrix;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// A sparse vertex gradient: `(vertex, [∂/∂x, ∂/∂y])`, sorted by vertex, each vertex once.
pub type VertexGradient = Vec<(u32, [f64; 2])>;

#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}
/// The scalar 2D cross product `a.x b.y − a.y b.x` (positive when `b` is counter-clockwise of `a`).
#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
#[inline]
fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

/// Sorts `(vertex, value)` contributions by vertex and sums those of the same vertex.
fn merge(mut entries: Vec<(u32, [f64; 2])>) -> VertexGradient {
    entries.sort_unstable_by_key(|e| e.0);
    let mut out: VertexGradient = Vec::with_capacity(entries.len());
    for (v, g) in entries {
        match out.last_mut() {
            Some((last, acc)) if *last == v => {
                acc[0] += g[0];
                acc[1] += g[1];
            }
            _ => out.push((v, g)),
        }
    }
    out
}

/// Length of the edge `[α, β]`: `L = |x_α − x_β|` (SN eq. 8, one term).
pub fn edge_length(x: &[[f64; 2]], edge: [u32; 2]) -> f64 {
    norm(sub(x[edge[0] as usize], x[edge[1] as usize]))
}

/// Length of every edge, in edge order.
pub fn edge_lengths(curves: &MultiMaterialCurves) -> Vec<f64> {
    let x = curves.vertices();
    curves.edges().iter().map(|&e| edge_length(x, e)).collect()
}

/// Gradient of one edge length with respect to its two end points (SN eq. 9):
/// `∂L/∂x_α = (x_α − x_β)/|x_α − x_β|` and `∂L/∂x_β = −∂L/∂x_α`. A zero-length edge has no
/// defined gradient; it gets zero (and is reported by `validate`).
pub fn edge_length_gradient(x: &[[f64; 2]], edge: [u32; 2]) -> [[f64; 2]; 2] {
    let d = sub(x[edge[0] as usize], x[edge[1] as usize]);
    let l = norm(d);
    if l > 0.0 {
        let u = [d[0] / l, d[1] / l];
        [u, [-u[0], -u[1]]]
    } else {
        [[0.0; 2]; 2]
    }
}

/// [`edge_length_gradient`] of every edge, in edge order: `[∂L/∂x_tail, ∂L/∂x_head]`.
pub fn edge_length_gradients(curves: &MultiMaterialCurves) -> Vec<[[f64; 2]; 2]> {
    let x = curves.vertices();
    curves.edges().iter().map(|&e| edge_length_gradient(x, e)).collect()
}

/// Length of every interface (indexed like [`Topology::interfaces`](super::Topology)): the sum of
/// its edge lengths (SN eq. 8).
pub fn interface_lengths(curves: &MultiMaterialCurves) -> Vec<f64> {
    let x = curves.vertices();
    let edges = curves.edges();
    curves
        .topology()
        .interfaces
        .par_iter()
        .map(|i| i.edges.iter().map(|&e| edge_length(x, edges[e as usize])).sum())
        .collect()
}

/// Gradient of each interface length: `∂𝓛_m/∂x_α = Σ_{edges (α, β) of m} (x_α − x_β)/|x_α − x_β|`
/// (SN eq. 1 and 9 in 2D).
pub fn interface_length_gradients(curves: &MultiMaterialCurves) -> Vec<VertexGradient> {
    let x = curves.vertices();
    let edges = curves.edges();
    curves
        .topology()
        .interfaces
        .par_iter()
        .map(|i| {
            let mut entries = Vec::with_capacity(2 * i.edges.len());
            for &e in &i.edges {
                let edge = edges[e as usize];
                let [g0, g1] = edge_length_gradient(x, edge);
                entries.push((edge[0], g0));
                entries.push((edge[1], g1));
            }
            merge(entries)
        })
        .collect()
}

/// Signed area of one cell by the shoelace formula, the 2D analogue of SN eq. 6 (divergence
/// theorem with `f(x) = x/2`): `A = ½ Σ_{(α, β) outward} (x_α − o) × (x_β − o)` over the cell's
/// counter-clockwise edges, `u × v = u_x v_y − u_y v_x`. The origin `o` (the cell's first vertex)
/// cancels on a closed boundary and keeps the products small far from the coordinate origin.
/// Positive for a correctly oriented cell.
pub fn cell_area(curves: &MultiMaterialCurves, cell: &Cell) -> f64 {
    let x = curves.vertices();
    let edges = curves.edges();
    let Some(&first) = cell.edges.first() else { return 0.0 };
    let o = x[edges[first as usize][0] as usize];
    let twice: f64 = cell.oriented_edges(edges).map(|[a, b]| cross(sub(x[a as usize], o), sub(x[b as usize], o))).sum();
    0.5 * twice
}

/// Area of every cell (indexed like [`Topology::cells`](super::Topology)).
pub fn cell_areas(curves: &MultiMaterialCurves) -> Vec<f64> {
    curves.topology().cells.par_iter().map(|c| cell_area(curves, c)).collect()
}

/// Gradient of one cell area, the 2D analogue of SN eq. 7.
///
/// Derivation: the edge `(α, β)` contributes `½ (x_α y_β − x_β y_α)` to `A`, whose derivative is
/// `½ (y_β, −x_β)` at its tail `α` and `½ (−y_α, x_α)` at its head `β`. A vertex `α` with
/// incoming edge `(γ, α)` and outgoing edge `(α, β)` thus has
/// `∂A/∂x_α = ½ (y_β − y_γ, x_γ − x_β) = ½ J(x_β − x_γ)` with `J(u) = (u_y, −u_x)` the clockwise
/// quarter turn. Writing `x_β − x_γ = (x_β − x_α) + (x_α − x_γ)` splits it per edge: **every
/// outward edge `(α, β)` contributes `½ J(x_β − x_α) = ½ L n` to both of its ends**, `n` being
/// its outward unit normal (on its right) and `L` its length. That form is translation-invariant
/// and is the one computed (on an open boundary the shoelace sum itself depends on the origin).
pub fn cell_area_gradient(curves: &MultiMaterialCurves, cell: &Cell) -> VertexGradient {
    let x = curves.vertices();
    let mut entries = Vec::with_capacity(2 * cell.edges.len());
    for [a, b] in cell.oriented_edges(curves.edges()) {
        let d = sub(x[b as usize], x[a as usize]);
        let g = [0.5 * d[1], -0.5 * d[0]];
        entries.push((a, g));
        entries.push((b, g));
    }
    merge(entries)
}

/// Area gradient of every cell (indexed like [`Topology::cells`](super::Topology)).
pub fn cell_area_gradients(curves: &MultiMaterialCurves) -> Vec<VertexGradient> {
    curves.topology().cells.par_iter().map(|c| cell_area_gradient(curves, c)).collect()
}

/// The angular sector of one region at a junction point, between two consecutive edges.
#[derive(Debug, Clone, PartialEq)]
pub struct Sector {
    /// The region filling the sector.
    pub material: Label,
    /// Interior angle of the region at the point, radians, in `(0, 2π)`; may exceed π.
    pub angle: f64,
    /// The bounding edges: `edges[0]` on the clockwise side, `edges[1]` counter-clockwise from it.
    pub edges: [u32; 2],
    /// Interfaces of the two bounding edges (indices into `Topology::interfaces`), same order.
    pub interfaces: [u32; 2],
    /// False when the two bounding edges disagree on which material lies between them (the
    /// curves are inconsistent at this point; `material` is then the one the first edge says).
    pub consistent: bool,
}

/// The regions' interior angles around one junction point, counter-clockwise.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionAngles {
    /// The junction point's vertex index.
    pub vertex: u32,
    /// One sector per incident edge, in counter-clockwise order; their angles sum to 2π.
    pub sectors: Vec<Sector>,
}

impl JunctionAngles {
    /// The angle of region `label` at this point (the sum of its sectors when it fills several),
    /// or `None` when the region does not touch the point.
    pub fn angle_of(&self, label: Label) -> Option<f64> {
        let mut found = None;
        for s in self.sectors.iter().filter(|s| s.material == label) {
            *found.get_or_insert(0.0) += s.angle;
        }
        found
    }

    /// The angle between the interfaces `[a, b]` and `[b, c]` measured inside their common region
    /// `b`, given as an interface pair (indices into `Topology::interfaces`, either order).
    pub fn angle_between(&self, first: u32, second: u32) -> Option<f64> {
        self.sectors
            .iter()
            .find(|s| s.interfaces == [first, second] || s.interfaces == [second, first])
            .map(|s| s.angle)
    }
}

/// Interior angle of every region at every junction point (the 2D analogue of SN eq. 10), in the
/// order of [`Topology::points`](super::Topology).
///
/// The incident edges are sorted by the polar angle `θ = atan2(Δy, Δx)` of the ray from the
/// point to their other end; the region between consecutive rays `i` and `i + 1` has angle
/// `θ_{i+1} − θ_i` (plus 2π for the last sector). Differences of sorted polar angles are right for
/// sectors wider than π and telescope to exactly 2π. The region left of a ray is the edge's `a`
/// side when the edge leaves the point, its `b` side when it arrives.
pub fn junction_angles(curves: &MultiMaterialCurves) -> Vec<JunctionAngles> {
    let x = curves.vertices();
    let edges = curves.edges();
    let mats = curves.materials();
    let topo = curves.topology();
    topo.points
        .par_iter()
        .map(|p| {
            let v = p.vertex;
            let o = x[v as usize];
            let mut rays: Vec<(f64, u32)> = p
                .edges
                .iter()
                .map(|&e| {
                    let [a, b] = edges[e as usize];
                    let other = if a == v { b } else { a };
                    let d = sub(x[other as usize], o);
                    (d[1].atan2(d[0]), e)
                })
                .collect();
            rays.sort_by(|l, r| l.0.total_cmp(&r.0).then(l.1.cmp(&r.1)));
            let n = rays.len();
            // Material on the left (counter-clockwise side) and right of the ray along edge e.
            let left = |e: u32| {
                let m = mats[e as usize];
                if edges[e as usize][0] == v { m[0] } else { m[1] }
            };
            let right = |e: u32| {
                let m = mats[e as usize];
                if edges[e as usize][0] == v { m[1] } else { m[0] }
            };
            let sectors = (0..n)
                .map(|i| {
                    let (t0, e0) = rays[i];
                    let (t1, e1) = rays[(i + 1) % n];
                    let angle = if i + 1 < n { t1 - t0 } else { t1 + TAU - t0 };
                    Sector {
                        material: left(e0),
                        angle,
                        edges: [e0, e1],
                        interfaces: [topo.edge_interface[e0 as usize], topo.edge_interface[e1 as usize]],
                        consistent: left(e0) == right(e1),
                    }
                })
                .collect();
            JunctionAngles { vertex: v, sectors }
        })
        .collect()
}

/// The discrete curvature of an interface at one of its chain-interior vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct VertexCurvature {
    /// The vertex index.
    pub vertex: u32,
    /// Index into `Topology::chains` and `Topology::interfaces`.
    pub chain: u32,
    /// Index into `Topology::interfaces` (equal to `chain`'s interface).
    pub interface: u32,
    /// Signed turning angle `φ ∈ (−π, π]` between the incoming and outgoing edge, positive for a
    /// left (counter-clockwise) turn along the edge direction.
    pub turning_angle: f64,
    /// Half the sum of the two incident edge lengths.
    pub dual_length: f64,
    /// `κ = φ / dual_length`, positive when the interface bulges into `b`.
    pub curvature: f64,
}

/// Curvature at every chain-interior vertex (those that are neither junction points nor ends or
/// branchings of their interface), chain by chain in [`Topology::chains`](super::Topology) order.
///
/// `κ = φ / ℓ*` with `φ = atan2(d₁ × d₂, d₁ · d₂)` the turning angle between the incoming
/// `d₁ = x_v − x_prev` and outgoing `d₂ = x_next − x_v` directions and `ℓ* = (|d₁| + |d₂|)/2`
/// the dual length. Chains run along their edges, which keep `a` on the left, so a left turn
/// (φ > 0) curves around `a`: the interface bulges into `b` and κ > 0 (module convention). On a
/// regular n-gon of radius R, κ = (2π/n)/(2R sin(π/n)) = 1/R + O(n⁻²). A vertex whose two edges
/// both have zero length is skipped (its curvature is undefined).
pub fn vertex_curvatures(curves: &MultiMaterialCurves) -> Vec<VertexCurvature> {
    let x = curves.vertices();
    let topo = curves.topology();
    // One flat pass: the chains are many and short, so per-chain buffers would cost more in
    // allocation than the arithmetic.
    let mut out = Vec::with_capacity(curves.num_edges());
    for (c, chain) in topo.chains.iter().enumerate() {
        chain_curvatures(x, c as u32, chain, &mut out);
    }
    out
}

fn chain_curvatures(x: &[[f64; 2]], c: u32, chain: &InterfaceChain, out: &mut Vec<VertexCurvature>) {
    let n = chain.vertices.len();
    let inner = if chain.closed { 0..n } else { 1..n.saturating_sub(1) };
    for k in inner {
        let prev = chain.vertices[(k + n - 1) % n];
        let v = chain.vertices[k];
        let next = chain.vertices[(k + 1) % n];
        let d1 = sub(x[v as usize], x[prev as usize]);
        let d2 = sub(x[next as usize], x[v as usize]);
        let dual_length = 0.5 * (norm(d1) + norm(d2));
        if !(dual_length > 0.0) {
            continue;
        }
        let turning_angle = cross(d1, d2).atan2(dot(d1, d2));
        out.push(VertexCurvature {
            vertex: v,
            chain: c,
            interface: chain.interface,
            turning_angle,
            dual_length,
            curvature: turning_angle / dual_length,
        });
    }
}

/// Mean curvature of one interface over its chain-interior vertices (never its junction points).
#[derive(Debug, Clone, PartialEq)]
pub struct InterfaceCurvature {
    /// The interface `[a, b]`, `a < b`.
    pub labels: [Label; 2],
    /// Number of vertices averaged over.
    pub vertices: usize,
    /// Plain mean of the vertex curvatures; `None` when the interface has no interior vertex.
    pub mean: Option<f64>,
    /// Dual-length-weighted mean `Σ φ / Σ ℓ*` (total turning over total dual length); `None` when
    /// the interface has no interior vertex.
    pub weighted_mean: Option<f64>,
}

/// Mean curvature per interface (indexed like `Topology::interfaces`), sign as in the module
/// documentation: `p_a − p_b = γ_ab κ_ab`.
pub fn interface_curvatures(curves: &MultiMaterialCurves) -> Vec<InterfaceCurvature> {
    let topo = curves.topology();
    let mut sums = vec![(0usize, 0.0f64, 0.0f64, 0.0f64); topo.interfaces.len()];
    for vc in vertex_curvatures(curves) {
        let s = &mut sums[vc.interface as usize];
        s.0 += 1;
        s.1 += vc.curvature;
        s.2 += vc.turning_angle;
        s.3 += vc.dual_length;
    }
    topo.interfaces
        .iter()
        .zip(sums)
        .map(|(i, (count, sum_k, sum_phi, sum_len))| InterfaceCurvature {
            labels: i.labels,
            vertices: count,
            mean: (count > 0).then(|| sum_k / count as f64),
            weighted_mean: (count > 0 && sum_len > 0.0).then(|| sum_phi / sum_len),
        })
        .collect()
}

/// The Gram blocks of SN §B.4.3 in 2D (lengths 𝓛 replace areas, areas A replace volumes).
#[derive(Debug, Clone, PartialEq)]
pub struct GramBlocks {
    /// `G_Γ[l, m] = Σ_i ∇_i 𝓛_l · ∇_i 𝓛_m`, interfaces × interfaces.
    pub g_gamma: DMatrix<f64>,
    /// `B_P[l, k] = Σ_i ∇_i A_k · ∇_i 𝓛_l`, interfaces × cells.
    pub b_p: DMatrix<f64>,
    /// `G_P[n, k] = Σ_i ∇_i A_k · ∇_i A_n`, cells × cells.
    pub g_p: DMatrix<f64>,
}

impl GramBlocks {
    /// `B_Γ[n, m] = Σ_i ∇_i 𝓛_m · ∇_i A_n = B_Pᵀ`, cells × interfaces.
    pub fn b_gamma(&self) -> DMatrix<f64> {
        self.b_p.transpose()
    }
}

/// Assembles the Gram blocks from the length and area gradients. Rows and columns follow
/// `Topology::interfaces` and `Topology::cells`. Each vertex couples only the few quantities
/// whose gradients touch it, so the cost is linear in the number of edges.
pub fn gram_blocks(curves: &MultiMaterialCurves) -> GramBlocks {
    let topo = curves.topology();
    let (nm, nc) = (topo.interfaces.len(), topo.cells.len());
    // (vertex, quantity, gradient) with interfaces numbered 0..nm and cells nm..nm+nc.
    let mut entries: Vec<(u32, usize, [f64; 2])> = Vec::new();
    for (m, grad) in interface_length_gradients(curves).into_iter().enumerate() {
        entries.extend(grad.into_iter().map(|(v, g)| (v, m, g)));
    }
    for (k, grad) in cell_area_gradients(curves).into_iter().enumerate() {
        entries.extend(grad.into_iter().map(|(v, g)| (v, nm + k, g)));
    }
    entries.sort_by_key(|e| (e.0, e.1));
    let mut full = DMatrix::<f64>::zeros(nm + nc, nm + nc);
    let mut start = 0;
    while start < entries.len() {
        let mut end = start;
        while end < entries.len() && entries[end].0 == entries[start].0 {
            end += 1;
        }
        for p in &entries[start..end] {
            for q in &entries[start..end] {
                full[(p.1, q.1)] += dot(p.2, q.2);
            }
        }
        start = end;
    }
    GramBlocks {
        g_gamma: full.view((0, 0), (nm, nm)).into_owned(),
        b_p: full.view((0, nm), (nm, nc)).into_owned(),
        g_p: full.view((nm, nm), (nc, nc)).into_owned(),
    }
}
