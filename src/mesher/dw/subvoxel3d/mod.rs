//! Sub-voxel vertex placement for the 3D mesher. The Delaunay-watershed vertices
//! are voxel centres of the two-voxel-thick boundary band, so every surface zig-zags by ±½ voxel
//! around the true interface and contact angles carry a resolution-dependent bias. This pass moves
//! the vertices onto the label boundary itself, keeping the connectivity:
//!
//! - **Staircase removal** (connectivity, before any move): see `dissolve_staircase` — the
//!   triangles lying along a digitised junction line are removed by merging their middle vertex
//!   into a line neighbour, so the line runs along the junction instead of across it, and thin
//!   strips of a cell–cell interface between two lines (a split 4-fold line) are collapsed. Each
//!   merge is checked locally (closed, oriented, no duplicate or zero-area triangle, every cell
//!   kept with positive volume, every contact of the image kept as an interface), the result
//!   once globally (after all rounds; per round only when that fails).
//! - **Line fragments** (connectivity, after the staircase): see `collapse_line_fragments` — a
//!   junction line of one or two edges whose materials also run along a longer line (a piece cut
//!   off by a tangle, e.g. where an 8-fold axis meets the ball surface) is collapsed onto one of
//!   its end points, with the same checks.
//! - **Sites** (found on demand in a voxel window around each vertex): the midpoint of every
//!   pair of face-adjacent voxels with labels `{a, b}`, a ≠ b — an unbiased sample of where the
//!   continuous interface crosses between them; and the centre of every 2×2 voxel square (a
//!   voxel-grid edge) holding three or more labels — a sample of a junction line.
//! - An **interface vertex** (all its triangles between the same `{a, b}`) is projected onto a
//!   local fit of the `{a, b}` sites within R: principal plane of the sites (total least squares)
//!   and over it a least-squares quadratic height `h(u, v)` (see `LocalSurface`), so curved
//!   interfaces are not flattened.
//! - A **junction-line vertex** (three materials, on a junction line) goes to the least-squares
//!   intersection of its branches: each pair of the line's materials is fitted (a plane, or plane +
//!   quadratic where the quadratic departs from the plane by more than `BRANCH_SAG`)
//!   from its sites within 3R farther than one voxel from the estimate (the digitised junction
//!   corrupts the nearest ones); Gauss–Newton on `Σ_i dist(p, surface_i)² + (t·(p − p₀))²`, with
//!   `t` the line direction (principal axis of the junction sites), so the vertex moves only
//!   across its line. Kept when it stays within R of its lattice position.
//! - A vertex of a line of **four or more materials** is placed the same way (branches: the
//!   material pairs that have sites).
//! - **Junction points** (where lines meet) stay fixed.
//! - **Pinning** (after smoothing): the third vertex of every triangle on a junction edge is
//!   projected onto the plane through that edge spanned by the edge and its branch's tangent
//!   plane at the junction, so the triangle leaves the junction along the interface's tangent —
//!   what a contact angle measures — rather than along a chord of the curved interface.
//! - **Box vertices** (on the box of voxel centres, where the closing faces of cut cells lie) are
//!   moved out by half a voxel onto the true image box (the outer faces of the border voxels), so a
//!   cut cell encloses its whole border voxels; a box vertex on the rim of a cut face is first
//!   projected like an interface vertex, then snapped.
//! - **Smoothing** (junction-preserving, Jacobi, factor ½; the junction lines first get 4× as
//!   many passes on their own, to straighten the lattice staircase): interface vertices move towards the
//!   mean of their neighbours and are re-projected onto their own fitted surface (so they stay in
//!   their interface); junction-line vertices move towards the mean of their two line neighbours
//!   and are re-projected onto their fitted line (they slide along it); junction points and box
//!   vertices stay fixed.
//!
//! R = `search_radius` × the coarsest voxel spacing. No vertex moves farther than R from its
//! lattice position. A triangle whose normal would turn by more than 120° or whose area would
//! collapse (below 1 % of its lattice area) moves its vertices back towards their lattice (box:
//! snapped) positions — only its interface vertices when it has moved ones (the line vertices
//! carry the contact angles), halfway at a time for `BACKOFF_STEPS` steps, then all the way —
//! until none is left; if the result still fails `validate()`, the lattice mesh is returned unchanged
//! and the report says so. Parallel over vertices, deterministic (each vertex's result depends on
//! the previous iterate only).
//!
//! The pass by stage: [`rounds`] the connectivity rounds (staircase merges, line fragments),
//! [`sites`] the site searches in the voxel window around a vertex, [`fits`] the local surface
//! and junction-line fits, [`placement`] the placement, smoothing, pinning and back-off.

mod fits;
mod placement;
mod rounds;
mod sites;
#[cfg(test)]
mod tests;

use super::{SubvoxelOptions, SubvoxelReport};
use crate::core::Label;
use crate::core::vector::{dot, sub};
use crate::image::LabelImage;
use crate::mesh::MultiMaterialMesh;

pub(crate) use fits::InterfaceFits;
use fits::LineFits;
use placement::place;
pub(crate) use rounds::KeptContacts;
use rounds::{cell_labels, checked_connectivity_rounds, rounds_on_junctions};

pub(super) type V3 = [f64; 3];

#[inline]
pub(super) fn axpy(a: f64, x: V3, y: V3) -> V3 {
    [a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2]]
}

#[inline]
pub(super) fn dist(a: V3, b: V3) -> f64 {
    dot(sub(a, b), sub(a, b)).sqrt()
}

/// Moves the vertices of a lattice mesh from [`super::mesh_3d`] onto the sub-voxel boundary (see
/// the module documentation).
pub fn refine_3d(
    mesh: &MultiMaterialMesh,
    image: &LabelImage,
    options: &SubvoxelOptions,
) -> (MultiMaterialMesh, SubvoxelReport) {
    refine_3d_with_fits(mesh, image, options, None, &KeptContacts::of(image))
}

/// [`refine_3d`], reusing the interface fits made ahead (`ahead`, see [`InterfaceFits`]) and the
/// image's contacts (`kept`, [`KeptContacts::of`] the image); the result is the same.
pub(crate) fn refine_3d_with_fits(
    mesh: &MultiMaterialMesh,
    image: &LabelImage,
    options: &SubvoxelOptions,
    ahead: Option<&InterfaceFits>,
    kept: &KeptContacts,
) -> (MultiMaterialMesh, SubvoxelReport) {
    // The connectivity rounds on one merge structure, each round's plan read off the junction
    // neighbourhood only ([`rounds_on_junctions`]), the result checked once globally. Should that
    // check fail, the rounds are redone on whole meshes with a `validate()` per round and its
    // fallback ([`checked_connectivity_rounds`]). Either way the mesh handed to the placement is
    // valid or the checked rounds' result.
    // The rounds are sequential: the other threads meanwhile fit the junction lines. Both read
    // the lattice mesh's topology, built here once rather than by whichever side comes first.
    // No round removes an interface the image has as a contact ([`KeptContacts`]).
    let _ = mesh.topology();
    let (fast, ahead_lines) = rayon::join(
        || rounds_on_junctions(mesh, kept).filter(|m| cell_labels(m) == cell_labels(mesh) && m.validate().is_valid()),
        || LineFits::ahead(mesh, image, options),
    );
    let current = fast.unwrap_or_else(|| checked_connectivity_rounds(mesh, kept));
    place(&current, image, options, ahead, Some(&ahead_lines))
}

/// The search radius R of the sub-voxel pass: `search_radius` (at least ½) × the coarsest
/// spacing.
pub(super) fn search_radius(image: &LabelImage, options: &SubvoxelOptions) -> f64 {
    let [sz, sy, sx] = image.spacing;
    options.search_radius.max(0.5) * sx.max(sy).max(sz)
}

/// The materials of the triangles around vertex `v`, ascending.
pub(super) fn vertex_materials(topo: &crate::mesh::Topology, materials: &[[Label; 2]], v: u32) -> Vec<Label> {
    let mut m: Vec<Label> = topo.vertex_triangles(v).iter().flat_map(|&t| materials[t as usize]).collect();
    m.sort_unstable();
    m.dedup();
    m
}

/// The voxel whose centre is exactly `p`, if any.
pub(super) fn lattice_voxel(image: &LabelImage, p: V3) -> Option<usize> {
    let [sz, sy, sx] = image.spacing;
    let [nz, ny, nx] = image.shape;
    let index = |c: f64, s: f64, n: usize| -> Option<usize> {
        let u = (c / s).round();
        (u >= 0.0 && u < n as f64).then_some(u as usize)
    };
    let (k, j, i) = (index(p[0], sx, nx)?, index(p[1], sy, ny)?, index(p[2], sz, nz)?);
    ([k as f64 * sx, j as f64 * sy, i as f64 * sz] == p).then_some((i * ny + j) * nx + k)
}
