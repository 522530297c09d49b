//! Tests of the sub-voxel pass: the fast paths (junction-view rounds, fits made ahead, window
//! site searches) against their straightforward references.

use super::fits::{InterfaceFits, LineFits};
use super::placement::place;
use super::rounds::{KeptContacts, checked_connectivity_rounds, rounds_on_junctions};
use super::sites::{Grid, MaterialWindow};
use super::*;

/// A 3D label image of 5 labels in irregular blobs (labels from a hash of 3-voxel blocks,
/// so 2-, 3- and 4-label squares all occur), anisotropic spacing.
fn blob_image() -> LabelImage {
    let shape = [14, 17, 19];
    let mut data = Vec::new();
    for i in 0..shape[0] {
        for j in 0..shape[1] {
            for k in 0..shape[2] {
                let h = ((i / 3) * 73 + (j / 3) * 151 + (k / 2) * 31 + (i + j + k) / 5) as u64;
                data.push((h.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 61) as Label % 5);
            }
        }
    }
    LabelImage::new(data, shape, [1.5, 1.0, 0.8]).expect("image")
}

/// The rounds on the junction view make the same merges as the rounds on whole meshes with
/// a `validate()` per round (the straightforward implementation, the oracle here): same
/// vertices, triangles and materials, on lattice meshes with staircases, split 4-fold lines
/// and 8-fold fragments (the 192³ block alignment of the 4-sector phantom, the 8-sector one,
/// the irregular anisotropic blobs).
#[test]
fn junction_view_rounds_equal_the_checked_rounds() {
    use crate::image::phantoms;
    use crate::mesher::dw::{DwOptions, mesh_3d};
    let tau = 2.0 * std::f64::consts::PI;
    let images = [
        phantoms::four_sectors([60; 3], [1.0; 3], 0.36 * 60.0, 0.3).expect("phantom").image,
        phantoms::sectors([48; 3], [1.0; 3], 0.36 * 48.0, 0.3, &[tau / 8.0; 8]).expect("phantom").image,
        blob_image(),
    ];
    let mut merged = 0;
    for (n, image) in images.iter().enumerate() {
        let lattice = mesh_3d(image, &DwOptions { min_distance: 2, ..DwOptions::lattice() }).expect("mesh").mesh;
        let kept = KeptContacts::of(image);
        let checked = checked_connectivity_rounds(&lattice, &kept);
        let fast = rounds_on_junctions(&lattice, &kept).expect("merged mesh");
        assert_eq!(fast.vertices(), checked.vertices(), "image {n}: vertices");
        assert_eq!(fast.triangles(), checked.triangles(), "image {n}: triangles");
        assert_eq!(fast.materials(), checked.materials(), "image {n}: materials");
        merged += lattice.num_vertices() - checked.num_vertices();
    }
    // The comparison is not vacuous: the rounds merged vertices.
    assert!(merged > 50, "{merged} vertices merged");
}

/// Interface fits made ahead from the lattice positions, and line fits made ahead on the
/// lattice mesh before the rounds, give the same refined mesh as fits made during the
/// placement, and are used for most interface and line vertices (anisotropic spacing, so the
/// lookup's voxel arithmetic is exercised).
#[test]
fn fits_made_ahead_change_nothing() {
    use crate::image::phantoms;
    use crate::mesher::dw::{DwOptions, mesh_3d};
    let p = phantoms::three_sectors([24, 40, 40], [2.0, 1.0, 1.0], 0.36 * 40.0, 0.3).expect("phantom");
    let image = &p.image;
    let lattice = mesh_3d(image, &DwOptions::lattice()).expect("mesh").mesh;
    let options = SubvoxelOptions::default();
    let [sz, sy, sx] = image.spacing;
    let voxels: Vec<usize> = lattice
        .vertices()
        .iter()
        .map(|q| image.index((q[2] / sz).round() as usize, (q[1] / sy).round() as usize, (q[0] / sx).round() as usize))
        .collect();
    let ahead = InterfaceFits::ahead(image, lattice.vertices(), &voxels, &vec![true; voxels.len()], &options);
    let (with, _) = refine_3d_with_fits(&lattice, image, &options, Some(&ahead), &KeptContacts::of(image));
    let (without, _) = refine_3d(&lattice, image, &options);
    assert_eq!(with.vertices(), without.vertices());
    assert_eq!(with.triangles(), without.triangles());
    // Most two-material vertices of the lattice mesh find their fit.
    let (mut interface, mut found) = (0, 0);
    for v in 0..lattice.num_vertices() as u32 {
        let m = vertex_materials(lattice.topology(), lattice.materials(), v);
        if m.len() == 2 {
            interface += 1;
            found += usize::from(ahead.get(image, lattice.vertices()[v as usize], &m).is_some());
        }
    }
    assert!(found * 10 > interface * 9, "{found} of {interface} interface vertices fitted ahead");

    // Line fits made ahead on the lattice mesh, used on the mesh after the rounds.
    let rounded = checked_connectivity_rounds(&lattice, &KeptContacts::of(image));
    let lines = LineFits::ahead(&lattice, image, &options);
    let (with, _) = place(&rounded, image, &options, None, Some(&lines));
    let (without, _) = place(&rounded, image, &options, None, None);
    assert_eq!(with.vertices(), without.vertices());
    let topo = rounded.topology();
    let (mut line_vertices, mut found) = (0, 0);
    for v in 0..rounded.num_vertices() as u32 {
        let m = vertex_materials(topo, rounded.materials(), v);
        if m.len() >= 3 {
            line_vertices += 1;
            found += usize::from(lines.get(image, rounded.vertices()[v as usize], &m).is_some());
        }
    }
    assert!(line_vertices > 20 && found * 2 > line_vertices, "{found} of {line_vertices} line vertices fitted ahead");
}

/// The one-pass window searches return exactly the sites, in the same order, of the
/// per-pair / per-set reference scans over the `u32` labels — also from a wider window
/// around a nearby point.
#[test]
fn window_site_searches_equal_the_reference_scans() {
    let image = blob_image();
    let [sz, sy, sx] = image.spacing;
    let [nz, ny, nx] = image.shape;
    let grid = Grid { image: &image, s: [sx, sy, sz], n: [nx, ny, nz] };
    let mut window = MaterialWindow::default();
    let (mut reference, mut fast, mut pairs) = (Vec::new(), Vec::new(), Vec::new());
    let material_sets: [&[Label]; 5] = [&[0, 1], &[1, 3], &[0, 2, 4], &[1, 2, 3, 4], &[0, 1, 2, 3, 4]];
    let (mut junction_total, mut pair_total, mut covered) = (0, 0, 0);
    for (n, &p) in [[3.0, 4.0, 5.0], [7.7, 8.1, 9.9], [0.0, 0.0, 0.0], [14.4, 16.0, 19.5], [10.2, 2.5, 6.0]]
        .iter()
        .enumerate()
    {
        for materials in material_sets {
            for (r, exclude) in [(3.0, -1.0), (9.0, 1.0), (5.5, 0.8)] {
                window.fill(&grid, p, r, materials);
                window.pair_sites(&grid, p, r, exclude, &mut pairs);
                let m = materials.len();
                for x in 0..m {
                    for y in x + 1..m {
                        grid.interface_sites(p, r, exclude, [materials[x], materials[y]], &mut reference);
                        assert_eq!(pairs[x * m + y], reference, "point {n}, pair {x},{y} of {materials:?}");
                        pair_total += reference.len();
                    }
                }
                if m >= 3 {
                    window.junction_sites(&grid, p, r, &mut fast);
                    grid.junction_sites(p, r, materials, &mut reference);
                    assert_eq!(fast, reference, "point {n}, junction {materials:?}");
                    junction_total += reference.len();
                }
                // A wider window, searched around a nearby point it covers: the same sites.
                window.fill(&grid, p, r + 1.6, materials);
                let q = [p[0] + 0.7, p[1] - 0.45, p[2] + 0.3];
                if window.covers(&grid, q, r) {
                    covered += 1;
                    window.pair_sites(&grid, q, r, exclude, &mut pairs);
                    for x in 0..m {
                        for y in x + 1..m {
                            grid.interface_sites(q, r, exclude, [materials[x], materials[y]], &mut reference);
                            assert_eq!(pairs[x * m + y], reference, "wide window, point {n}, pair {x},{y}");
                        }
                    }
                    if m >= 3 {
                        window.junction_sites(&grid, q, r, &mut fast);
                        grid.junction_sites(q, r, materials, &mut reference);
                        assert_eq!(fast, reference, "wide window, point {n}, junction {materials:?}");
                    }
                }
            }
        }
    }
    // The comparison is not vacuous.
    assert!(pair_total > 1000 && junction_total > 50, "{pair_total} pair sites, {junction_total} junction sites");
    assert!(covered > 20, "{covered} wide-window searches");
}
