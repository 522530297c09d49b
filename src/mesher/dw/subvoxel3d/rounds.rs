//! The connectivity rounds of the sub-voxel pass, before any vertex moves: the staircase of a
//! digitised junction line dissolved by merging vertices into line neighbours, line fragments
//! collapsed onto their ends, each merge checked locally on a [`MergeMesh`], the result globally.
//! No merge removes the last triangle of an interface the image has ([`KeptContacts`]): a merge
//! that would is refused like one that opens a cell, so the small contacts of a dense aggregate
//! (a few voxel faces between cells that meet near a junction) stay in the mesh.

use super::{V3, dist};
use crate::core::Label;
use crate::core::vector::{cross, dot, sub};
use crate::mesh::MultiMaterialMesh;

/// The staircase rounds, then the fragment rounds, on one [`MergeMesh`] of the whole mesh: the
/// same merges, in the same order, as [`checked_connectivity_rounds`] when all of its rounds pass
/// their check (the rule), at a fraction of the cost. Each round's plan
/// ([`staircase_merges`], [`fragment_plans`]) reads only the junction lines, their points and
/// the triangles around their vertices, so it is computed on the **junction view**: the live
/// triangles with a vertex in a set `J`, on all vertices. The view gives the same plan as the
/// whole mesh when `J` holds every end of an edge with three or more triangles, since then the
/// view holds every triangle around each such vertex (so the same junction edges, lines and
/// points, numbered in the same relative order) and the rung test sees whole edges. Initially
/// `J` is the ends of those edges; a merge `b → a` only changes triangles at `a`, so a new such
/// edge has `a` as one end and a neighbour of `a` as the other: adding `a`'s star after each
/// merge keeps the invariant. The merge checks ([`MergeMesh::try_merge`]) see whole stars and the
/// whole-mesh cell tallies. `None` when the merged mesh cannot be built.
pub(super) fn rounds_on_junctions(mesh: &MultiMaterialMesh, kept: &KeptContacts) -> Option<MultiMaterialMesh> {
    let topo = mesh.topology();
    let mut near = vec![false; mesh.num_vertices()];
    for (e, &[u, v]) in topo.edges.iter().enumerate() {
        if topo.edge_triangles(e as u32).len() >= 3 {
            near[u as usize] = true;
            near[v as usize] = true;
        }
    }
    let mut work = MergeMesh::new(mesh, kept);
    let mut merged_any = false;
    let mut accepted: Vec<(u32, u32)> = Vec::new();
    for _ in 0..STAIRCASE_ROUNDS {
        let view = work.junction_view(&near)?;
        let merges = staircase_merges(&view);
        accepted.clear();
        accepted.extend(merges.iter().copied().filter(|&(b, into)| work.try_merge(b, into)));
        if accepted.is_empty() {
            break;
        }
        work.mark_stars(&accepted, &mut near);
        merged_any = true;
    }
    for _ in 0..FRAGMENT_ROUNDS {
        let view = work.junction_view(&near)?;
        let merges = merge_fragments(&mut work, &fragment_plans(&view));
        if merges.is_empty() {
            break;
        }
        work.mark_stars(&merges, &mut near);
        merged_any = true;
    }
    if merged_any { work.into_mesh() } else { Some(mesh.clone()) }
}

/// The staircase rounds ([`dissolve_staircase`]), then the fragment rounds
/// ([`collapse_line_fragments`]), each until nothing changes, each round's result checked by
/// `validate()` (with its fallback): the slow path of [`refine_3d`].
pub(super) fn checked_connectivity_rounds(mesh: &MultiMaterialMesh, kept: &KeptContacts) -> MultiMaterialMesh {
    let mut current = mesh.clone();
    for _ in 0..STAIRCASE_ROUNDS {
        match dissolve_staircase(&current, kept) {
            Some(cleaned) => current = cleaned,
            None => break,
        }
    }
    for _ in 0..FRAGMENT_ROUNDS {
        match collapse_line_fragments(&current, kept) {
            Some(cleaned) => current = cleaned,
            None => break,
        }
    }
    current
}

/// The labels of the mesh's cells, ascending.
pub(super) fn cell_labels(mesh: &MultiMaterialMesh) -> Vec<Label> {
    mesh.topology().cells.iter().map(|c| c.label).collect()
}

/// The round's result when it keeps every cell and every kept contact of `before`, and passes
/// `validate()`.
fn accept_round(
    cleaned: Option<MultiMaterialMesh>,
    before: &MultiMaterialMesh,
    kept: &KeptContacts,
) -> Option<MultiMaterialMesh> {
    cleaned.filter(|m| {
        cell_labels(m) == cell_labels(before) && kept.kept_by(before, m) && m.validate().is_valid()
    })
}

/// The interfaces the rounds must not remove: the contacts of the image the mesh report checks
/// ([`crate::mesher::report::is_resolved_contact`], [`crate::mesher::dw::contacts::image_contacts`]),
/// sorted. A pair below that (few faces, or one row of faces), or absent from the image (a
/// spurious interface of the lattice mesh), may go.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct KeptContacts(Vec<[Label; 2]>);

impl KeptContacts {
    /// The contacts of `image` (see the type's documentation).
    pub(crate) fn of(image: &crate::image::LabelImage) -> Self {
        Self(crate::mesher::dw::contacts::image_contacts(image))
    }

    /// The given contacts (pairs `a < b`, any order).
    pub(crate) fn new(mut pairs: Vec<[Label; 2]>) -> Self {
        pairs.sort_unstable();
        pairs.dedup();
        Self(pairs)
    }

    fn contains(&self, pair: [Label; 2]) -> bool {
        self.0.binary_search(&pair).is_ok()
    }

    /// Whether every kept contact that is an interface of `before` is one of `after` too.
    fn kept_by(&self, before: &MultiMaterialMesh, after: &MultiMaterialMesh) -> bool {
        let pairs = |m: &MultiMaterialMesh| {
            let mut p: Vec<[Label; 2]> = m.materials().iter().copied().filter(|&p| self.contains(p)).collect();
            p.sort_unstable();
            p.dedup();
            p
        };
        pairs(before) == pairs(after)
    }
}

/// Rounds of [`collapse_line_fragments`] (a collapse can leave a shorter fragment next to it).
const FRAGMENT_ROUNDS: usize = 8;

/// Longest junction line, in edges, that [`collapse_line_fragments`] treats as a fragment.
const FRAGMENT_MAX_EDGES: usize = 2;

/// Where several cells meet in a point that the voxels cannot resolve (the pole where an 8-fold
/// axis meets the ball surface, a tangled multi-fold axis), a junction line is interrupted: a long
/// line of materials M stops at a junction point, and a separate line of the same materials M
/// with one or two edges lies beyond it, its angles off by 40–90° (its edges sit in the tangle).
/// Such a **fragment** — an open line of at most [`FRAGMENT_MAX_EDGES`] edges, both ends junction
/// points, whose material set also occurs on a longer line — is collapsed onto one of its ends:
/// the end whose junction point has more materials (then the smaller vertex index), or the other
/// end when the first merge onto it is refused; its other vertices are merged into that end. Each
/// merge is checked locally as in [`dissolve_staircase`] (fragments sharing a vertex wait for
/// the next round), the result globally (as there), with the same fallback.
/// Returns `None` when nothing was collapsed.
fn collapse_line_fragments(mesh: &MultiMaterialMesh, kept: &KeptContacts) -> Option<MultiMaterialMesh> {
    let plans = fragment_plans(mesh);
    if plans.is_empty() {
        return None;
    }
    let mut work = MergeMesh::new(mesh, kept);
    let merges = merge_fragments(&mut work, &plans);
    if merges.is_empty() {
        return None;
    }
    accept_round(work.into_mesh(), mesh, kept).or_else(|| dissolve_staircase_by_halving(mesh, &merges, kept))
}

/// The fragments of one round of [`collapse_line_fragments`]: per fragment its vertices and its
/// two ends, preferred end first; fragments sharing a vertex with an earlier one wait.
fn fragment_plans(mesh: &MultiMaterialMesh) -> Vec<(Vec<u32>, [u32; 2])> {
    let topo = mesh.topology();
    let nv = mesh.num_vertices();
    let mut point_materials = vec![0usize; nv];
    for p in &topo.points {
        point_materials[p.vertex as usize] = p.materials.len();
    }
    let mut longest_by_materials: std::collections::HashMap<&[Label], usize> = std::collections::HashMap::new();
    for l in &topo.lines {
        let e = longest_by_materials.entry(l.materials.as_slice()).or_insert(0);
        *e = (*e).max(l.edges.len());
    }
    let longest = |m: &Vec<Label>| longest_by_materials.get(m.as_slice()).copied().unwrap_or(0);
    let mut locked = vec![false; nv];
    let mut plans: Vec<(Vec<u32>, [u32; 2])> = Vec::new();
    for line in &topo.lines {
        let n = line.edges.len();
        if line.closed || n == 0 || n > FRAGMENT_MAX_EDGES || line.vertices.len() != n + 1 {
            continue;
        }
        if longest(&line.materials) <= n {
            continue;
        }
        let (first, last) = (line.vertices[0], line.vertices[n]);
        if point_materials[first as usize] == 0 || point_materials[last as usize] == 0 {
            continue;
        }
        let key = |v: u32| (std::cmp::Reverse(point_materials[v as usize]), v);
        if line.vertices.iter().any(|&v| locked[v as usize]) {
            continue;
        }
        for &v in &line.vertices {
            locked[v as usize] = true;
        }
        let ends = if key(first) <= key(last) { [first, last] } else { [last, first] };
        plans.push((line.vertices.clone(), ends));
    }
    plans
}

/// Collapses each planned fragment in `work` (onto its preferred end; when the first merge onto
/// it is refused, onto the other end); returns the merges made, in order.
fn merge_fragments(work: &mut MergeMesh, plans: &[(Vec<u32>, [u32; 2])]) -> Vec<(u32, u32)> {
    let mut merges: Vec<(u32, u32)> = Vec::new();
    for (vertices, ends) in plans {
        for into in ends {
            let mut done = Vec::new();
            for &v in vertices.iter().filter(|&&v| v != *into) {
                if work.try_merge(v, *into) {
                    done.push((v, *into));
                } else if done.is_empty() {
                    break;
                }
            }
            if !done.is_empty() {
                merges.extend(done);
                break;
            }
        }
    }
    merges
}

/// Rounds of [`dissolve_staircase`].
const STAIRCASE_ROUNDS: usize = 3;

/// The digitised junction line is a staircase: consecutive line vertices alternate between the
/// two sides of the true line, joined by edges *across* it, and the triangles with all three
/// vertices on the line (two of their edges line edges) lie along the line, so the angles around
/// those edges say nothing about the interfaces. Each such triangle's middle vertex (shared by
/// its two line edges) is merged into the other end of the shorter of those two edges (greedily,
/// triangle order, each vertex in at most one merge per round; junction points never move). The
/// triangles that become degenerate are dropped, as are pairs of triangles that become equal
/// (same vertices, same materials, opposite windings: a fold of one interface onto itself).
///
/// Each merge is checked locally, on the triangles around the surviving vertex, against the
/// merges already applied (see [`MergeMesh::try_merge`]): a merge that would open or misorient a
/// cell, duplicate a triangle, make a zero-area triangle, empty a cell or turn its volume
/// non-positive is skipped, and the others are kept — so one bad merge (e.g. where two staircase
/// steps share a neighbourhood) no longer costs its neighbours theirs. The result is then checked
/// once more globally (every cell present, and `validate()`: this is the slow path of
/// [`refine_3d`]); should that ever fail, the round falls back to
/// [`dissolve_staircase_by_halving`]. Returns `None` when no merge could be kept.
fn dissolve_staircase(mesh: &MultiMaterialMesh, kept: &KeptContacts) -> Option<MultiMaterialMesh> {
    let merges = staircase_merges(mesh);
    if merges.is_empty() {
        return None;
    }
    let mut work = MergeMesh::new(mesh, kept);
    let accepted: Vec<(u32, u32)> = merges.iter().copied().filter(|&(b, into)| work.try_merge(b, into)).collect();
    if accepted.is_empty() {
        return None;
    }
    accept_round(work.into_mesh(), mesh, kept).or_else(|| dissolve_staircase_by_halving(mesh, &merges, kept))
}

/// The slow, global fallback of [`dissolve_staircase`]: the largest valid subsets of `merges`
/// found by recursive halving, each subset checked by a full `validate()`.
fn dissolve_staircase_by_halving(
    mesh: &MultiMaterialMesh,
    merges: &[(u32, u32)],
    kept: &KeptContacts,
) -> Option<MultiMaterialMesh> {
    let mut accepted: Vec<(u32, u32)> = Vec::new();
    let mut result = None;
    let mut pending: Vec<&[(u32, u32)]> = vec![merges];
    while let Some(chunk) = pending.pop() {
        let mut trial = accepted.clone();
        trial.extend_from_slice(chunk);
        if let Some(m) = apply_merges(mesh, &trial, kept) {
            accepted = trial;
            result = Some(m);
        } else if chunk.len() > 1 {
            let (a, b) = chunk.split_at(chunk.len() / 2);
            // Popped last first: `a` is tried before `b`.
            pending.push(b);
            pending.push(a);
        }
    }
    result
}

/// A triangle soup under vertex merges, with what the local validity check of a merge needs:
/// the live triangles around each vertex, per cell its triangle count and signed volume, and per
/// kept contact ([`KeptContacts`]) its triangle count.
struct MergeMesh<'a> {
    x: &'a [V3],
    tris: Vec<[u32; 3]>,
    mats: Vec<[Label; 2]>,
    alive: Vec<bool>,
    /// Triangles around each vertex (may hold dead ones; filtered on use).
    star: Vec<Vec<u32>>,
    /// Cell labels (ascending, exterior 0 excluded), their triangle counts and 6× volumes.
    cell_labels: Vec<Label>,
    cell_triangles: Vec<usize>,
    cell_volume6: Vec<f64>,
    /// Reference point of the volume sums (keeps the products small).
    origin: V3,
    /// Per triangle, its slot in `contact_triangles` when its pair is a kept contact, else
    /// `u32::MAX`.
    contact_slot: Vec<u32>,
    /// Live triangles of each kept contact that is an interface of the mesh.
    contact_triangles: Vec<usize>,
}

impl<'a> MergeMesh<'a> {
    fn new(mesh: &'a MultiMaterialMesh, kept: &KeptContacts) -> Self {
        let x = mesh.vertices();
        let tris = mesh.triangles().to_vec();
        let mats = mesh.materials().to_vec();
        let mut star = vec![Vec::new(); x.len()];
        for (t, tri) in tris.iter().enumerate() {
            for &v in tri {
                star[v as usize].push(t as u32);
            }
        }
        let cell_labels: Vec<Label> = mesh.topology().cells.iter().map(|c| c.label).collect();
        let origin = x.first().copied().unwrap_or([0.0; 3]);
        let mut slot_of: std::collections::HashMap<[Label; 2], u32> = std::collections::HashMap::new();
        let mut contact_triangles: Vec<usize> = Vec::new();
        let contact_slot: Vec<u32> = mats
            .iter()
            .map(|&pair| {
                if !kept.contains(pair) {
                    return u32::MAX;
                }
                let slot = *slot_of.entry(pair).or_insert_with(|| {
                    contact_triangles.push(0);
                    (contact_triangles.len() - 1) as u32
                });
                contact_triangles[slot as usize] += 1;
                slot
            })
            .collect();
        let mut work = Self {
            x,
            alive: vec![true; tris.len()],
            tris,
            mats,
            star,
            cell_triangles: vec![0; cell_labels.len()],
            cell_volume6: vec![0.0; cell_labels.len()],
            cell_labels,
            origin,
            contact_slot,
            contact_triangles,
        };
        for t in 0..work.tris.len() {
            let (tri, mat) = (work.tris[t], work.mats[t]);
            work.account(tri, mat, 1.0);
        }
        work
    }

    fn cell(&self, label: Label) -> Option<usize> {
        self.cell_labels.binary_search(&label).ok()
    }

    /// 6 × signed volume of the tetrahedron (origin, triangle): the triangle's share of the
    /// divergence-theorem volume of the cell it faces outward from.
    fn volume6(&self, tri: [u32; 3]) -> f64 {
        let [a, b, c] = tri.map(|v| sub(self.x[v as usize], self.origin));
        dot(a, cross(b, c))
    }

    /// Adds (`sign` = 1) or removes (−1) a triangle's contribution to its cells' tallies. The
    /// normal points from `mat[0]` into `mat[1]`, so it is outward for `mat[0]`.
    fn account(&mut self, tri: [u32; 3], mat: [Label; 2], sign: f64) {
        let v = self.volume6(tri);
        for (side, &label) in mat.iter().enumerate() {
            if let Some(c) = self.cell(label) {
                self.cell_volume6[c] += sign * if side == 0 { v } else { -v };
                if sign > 0.0 {
                    self.cell_triangles[c] += 1;
                } else {
                    self.cell_triangles[c] -= 1;
                }
            }
        }
    }

    fn live_star(&self, v: u32) -> Vec<u32> {
        let mut s: Vec<u32> = self.star[v as usize].iter().copied().filter(|&t| self.alive[t as usize]).collect();
        s.sort_unstable();
        s.dedup();
        s
    }

    /// Merges vertex `b` into `a` when the result stays valid around `a`; returns whether it did.
    ///
    /// Only triangles around `b` change (those holding `a` too collapse and go; the others have
    /// `b` replaced by `a`), so every edge whose triangles change is incident to `a` afterwards,
    /// except the edges of a dropped fold pair, whose opposite windings cancel on them. The check:
    /// no new triangle has zero area (the `validate()` criterion); two triangles with the same
    /// vertices after the merge must be a fold (same materials, opposite windings; both go);
    /// around every edge at `a`, every cell has an even number of triangles whose directed edges
    /// cancel (closed and consistently oriented); no cell loses its last triangle or gets a
    /// non-positive volume; no kept contact loses its last triangle.
    fn try_merge(&mut self, b: u32, a: u32) -> bool {
        let star_b = self.live_star(b);
        let star_a = self.live_star(a);
        let mut removed: Vec<u32> = Vec::new();
        let mut changed: Vec<(u32, [u32; 3])> = Vec::new();
        for &t in &star_b {
            let tri = self.tris[t as usize];
            if tri.contains(&a) {
                removed.push(t);
            } else {
                changed.push((t, tri.map(|v| if v == b { a } else { v })));
            }
        }
        for &(_, tri) in &changed {
            let [p, q, r] = tri.map(|v| self.x[v as usize]);
            let (e1, e2, e3) = (sub(q, p), sub(r, p), sub(r, q));
            let n = cross(e1, e2);
            let longest = dot(e1, e1).max(dot(e2, e2)).max(dot(e3, e3));
            if dot(n, n).sqrt() <= crate::mesh::validate::DEGENERATE_RATIO * longest {
                return false;
            }
        }
        // The triangles around `a` afterwards (id, vertices).
        let mut around: Vec<(u32, [u32; 3])> =
            star_a.iter().filter(|t| !removed.contains(t)).map(|&t| (t, self.tris[t as usize])).collect();
        around.extend_from_slice(&changed);
        let key = |tri: [u32; 3]| {
            let mut k = tri;
            k.sort_unstable();
            k
        };
        let mut keyed: Vec<([u32; 3], usize)> = around.iter().enumerate().map(|(i, &(_, tri))| (key(tri), i)).collect();
        keyed.sort_unstable();
        let mut dropped = vec![false; around.len()];
        let mut i = 0;
        while i < keyed.len() {
            let mut j = i + 1;
            while j < keyed.len() && keyed[j].0 == keyed[i].0 {
                j += 1;
            }
            match j - i {
                1 => {}
                2 => {
                    let (p, q) = (around[keyed[i].1], around[keyed[i + 1].1]);
                    let same_materials = self.mats[p.0 as usize] == self.mats[q.0 as usize];
                    // Opposite windings: q's cycle is p's reversed.
                    let reversed = (0..3).any(|s| (0..3).all(|k| p.1[k] == q.1[(s + 3 - k) % 3]));
                    if !(same_materials && reversed) {
                        return false;
                    }
                    dropped[keyed[i].1] = true;
                    dropped[keyed[i + 1].1] = true;
                }
                _ => return false,
            }
            i = j;
        }
        let kept: Vec<(u32, [u32; 3])> =
            around.iter().zip(&dropped).filter(|(_, d)| !**d).map(|(t, _)| *t).collect();
        // Edges at `a`: per neighbour, per cell, (count, directed sum).
        let mut neighbours: Vec<u32> = kept.iter().flat_map(|&(_, tri)| tri).filter(|&v| v != a).collect();
        neighbours.extend(removed.iter().flat_map(|&t| self.tris[t as usize]).filter(|&v| v != a && v != b));
        neighbours.sort_unstable();
        neighbours.dedup();
        let mut tally: Vec<(Label, i32)> = Vec::new();
        for &c in &neighbours {
            tally.clear();
            for &(t, tri) in &kept {
                let Some(k) = (0..3).find(|&k| tri[k] == a) else { continue };
                let forward = if tri[(k + 1) % 3] == c {
                    1
                } else if tri[(k + 2) % 3] == c {
                    -1
                } else {
                    continue;
                };
                let [l0, l1] = self.mats[t as usize];
                if l0 != 0 {
                    tally.push((l0, forward));
                }
                if l1 != 0 {
                    tally.push((l1, -forward));
                }
            }
            tally.sort_unstable();
            let mut s = 0;
            while s < tally.len() {
                let (mut e, mut sum) = (s, 0);
                while e < tally.len() && tally[e].0 == tally[s].0 {
                    sum += tally[e].1;
                    e += 1;
                }
                if (e - s) % 2 == 1 || sum != 0 {
                    return false;
                }
                s = e;
            }
        }
        // Cells: counts and volumes after the change.
        let before = (self.cell_triangles.clone(), self.cell_volume6.clone());
        let gone: Vec<u32> = removed
            .iter()
            .copied()
            .chain(around.iter().zip(&dropped).filter(|(_, d)| **d).map(|(t, _)| t.0))
            .collect();
        let mut contacts_lost: Vec<u32> =
            gone.iter().map(|&t| self.contact_slot[t as usize]).filter(|&s| s != u32::MAX).collect();
        contacts_lost.sort_unstable();
        if contacts_lost
            .chunk_by(|a, b| a == b)
            .any(|run| run.len() >= self.contact_triangles[run[0] as usize])
        {
            return false;
        }
        for &t in &gone {
            let (tri, mat) = (self.tris[t as usize], self.mats[t as usize]);
            self.account(tri, mat, -1.0);
        }
        for &(t, tri) in &changed {
            if gone.contains(&t) {
                continue;
            }
            let mat = self.mats[t as usize];
            self.account(self.tris[t as usize], mat, -1.0);
            self.account(tri, mat, 1.0);
        }
        let cells_ok = self.cell_triangles.iter().all(|&n| n > 0) && self.cell_volume6.iter().all(|&v| v > 0.0);
        if !cells_ok {
            (self.cell_triangles, self.cell_volume6) = before;
            return false;
        }
        // Commit. A changed triangle that is also dropped holds its old vertices (already gone).
        for &t in &gone {
            self.alive[t as usize] = false;
        }
        for &s in &contacts_lost {
            self.contact_triangles[s as usize] -= 1;
        }
        for &(t, tri) in &changed {
            if !gone.contains(&t) {
                self.tris[t as usize] = tri;
            }
        }
        self.star[a as usize] = kept.iter().map(|&(t, _)| t).collect();
        self.star[b as usize].clear();
        true
    }

    /// The live triangles with a vertex marked in `near`, in index order, as a mesh on all the
    /// vertices (see [`rounds_on_junctions`]); `None` if it cannot be built.
    fn junction_view(&self, near: &[bool]) -> Option<MultiMaterialMesh> {
        let (triangles, materials): (Vec<[u32; 3]>, Vec<[Label; 2]>) = (0..self.tris.len())
            .filter(|&t| self.alive[t] && self.tris[t].iter().any(|&v| near[v as usize]))
            .map(|t| (self.tris[t], self.mats[t]))
            .unzip();
        MultiMaterialMesh::new(self.x.to_vec(), triangles, materials).ok()
    }

    /// Marks in `near` every vertex of the live triangles around the surviving vertex of each
    /// merge (see [`rounds_on_junctions`]).
    fn mark_stars(&self, merges: &[(u32, u32)], near: &mut [bool]) {
        for &(_, a) in merges {
            for t in self.live_star(a) {
                for v in self.tris[t as usize] {
                    near[v as usize] = true;
                }
            }
        }
    }

    /// The merged mesh, unused vertices dropped (`None` if it cannot be built).
    fn into_mesh(self) -> Option<MultiMaterialMesh> {
        let (triangles, materials): (Vec<[u32; 3]>, Vec<[Label; 2]>) =
            (0..self.tris.len()).filter(|&t| self.alive[t]).map(|t| (self.tris[t], self.mats[t])).unzip();
        Some(MultiMaterialMesh::new(self.x.to_vec(), triangles, materials).ok()?.without_unused_vertices())
    }
}

/// The staircase merges `(b, into)` of one round: the middle vertex `b` of every triangle with
/// two edges on one junction line, merged into the nearer of the other two; then the **rungs** of
/// split multi-material lines: an interface edge (two triangles, both between two cells, every
/// vertex of both on a junction) joining vertices of two different lines (or a line and a junction
/// point), whose line vertex is merged into the other end. A digitised 4-fold line often comes out
/// as two triple lines ([1,2,3] and [1,3,4]) one voxel apart with a strip of a diagonal interface
/// ({1,3}) between them; merging its rungs collapses the strip onto one 4-material line. No vertex
/// takes part in two merges; junction points never move.
pub(super) fn staircase_merges(mesh: &MultiMaterialMesh) -> Vec<(u32, u32)> {
    let topo = mesh.topology();
    let tris = mesh.triangles();
    let x = mesh.vertices();
    let nv = x.len();
    let mut is_point = vec![false; nv];
    for p in &topo.points {
        is_point[p.vertex as usize] = true;
    }
    let mut locked = vec![false; nv];
    let mut merges = Vec::new();
    for (t, tri) in tris.iter().enumerate() {
        let te = topo.triangle_edges[t];
        let lines: Vec<u32> = te.iter().map(|&e| topo.edge_line[e as usize]).collect();
        // Edge k joins tri[k] and tri[(k+1)%3]; the vertex shared by edges k and k+2 is tri[k].
        for k in 0..3 {
            let (e_next, e_prev) = (k, (k + 2) % 3);
            let l = lines[e_next];
            if l == u32::MAX || lines[e_prev] != l {
                continue;
            }
            let b = tri[k] as usize;
            let (a, c) = (tri[(k + 1) % 3] as usize, tri[(k + 2) % 3] as usize);
            if is_point[b] || locked[b] {
                continue;
            }
            let into = if dist(x[a], x[b]) <= dist(x[c], x[b]) { a } else { c };
            if locked[into] {
                continue;
            }
            merges.push((b as u32, into as u32));
            locked[b] = true;
            locked[into] = true;
            break;
        }
    }
    // Rungs of a split multi-material line (see the function documentation).
    {
        let mats = mesh.materials();
        let mut vline = vec![u32::MAX; nv];
        for &e in &topo.junction_edges {
            let l = topo.edge_line[e as usize];
            for v in topo.edges[e as usize] {
                let v = v as usize;
                if vline[v] == u32::MAX {
                    vline[v] = l;
                } else if vline[v] != l {
                    is_point[v] = true;
                }
            }
        }
        let on_junction = |v: u32| vline[v as usize] != u32::MAX || is_point[v as usize];
        for (e, &[u, v]) in topo.edges.iter().enumerate() {
            if topo.edge_line[e] != u32::MAX {
                continue;
            }
            let ts = topo.edge_triangles(e as u32);
            if ts.len() != 2 || ts.iter().any(|&t| mats[t as usize][0] == 0) {
                continue;
            }
            if !ts.iter().all(|&t| tris[t as usize].iter().all(|&w| on_junction(w))) {
                continue;
            }
            let (pu, pv) = (is_point[u as usize], is_point[v as usize]);
            if !pu && !pv && vline[u as usize] == vline[v as usize] {
                continue;
            }
            let (b, into) = if pu { (v, u) } else { (u, v) };
            if is_point[b as usize] || locked[b as usize] || locked[into as usize] {
                continue;
            }
            merges.push((b, into));
            locked[b as usize] = true;
            locked[into as usize] = true;
        }
    }
    merges
}

/// `mesh` with each merge `(b, into)` applied (vertex `b` replaced by `into`, collapsed
/// triangles dropped), when the result is valid and keeps every cell.
fn apply_merges(mesh: &MultiMaterialMesh, merges: &[(u32, u32)], kept: &KeptContacts) -> Option<MultiMaterialMesh> {
    let tris = mesh.triangles();
    let x = mesh.vertices();
    let mut target: Vec<u32> = (0..x.len() as u32).collect();
    for &(b, into) in merges {
        target[b as usize] = into;
    }
    let mut keep: Vec<([u32; 3], [Label; 2])> = Vec::with_capacity(tris.len());
    for (t, tri) in tris.iter().enumerate() {
        let m = tri.map(|v| target[v as usize]);
        if m[0] != m[1] && m[1] != m[2] && m[0] != m[2] {
            keep.push((m, mesh.materials()[t]));
        }
    }
    // Drop pairs that became the same triangle of the same interface.
    let mut order: Vec<usize> = (0..keep.len()).collect();
    let key = |i: usize| {
        let mut v = keep[i].0;
        v.sort_unstable();
        (v, keep[i].1)
    };
    order.sort_by_key(|&i| (key(i), i));
    let mut drop_it = vec![false; keep.len()];
    for w in order.windows(2) {
        if key(w[0]) == key(w[1]) && !drop_it[w[0]] {
            drop_it[w[0]] = true;
            drop_it[w[1]] = true;
        }
    }
    let (triangles, materials): (Vec<[u32; 3]>, Vec<[Label; 2]>) =
        keep.into_iter().zip(drop_it).filter(|(_, d)| !d).map(|(k, _)| k).unzip();
    let cleaned = MultiMaterialMesh::new(x.to_vec(), triangles, materials).ok()?.without_unused_vertices();
    // Every cell must survive (a tiny cell could otherwise fold away entirely), and every kept
    // contact; a sliver interface along a line whose labels are no contact of the image may go.
    (cell_labels(&cleaned) == cell_labels(mesh) && kept.kept_by(mesh, &cleaned) && cleaned.validate().is_valid())
        .then_some(cleaned)
}
