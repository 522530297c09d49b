//! Quickstart: a label image in; tensions and pressures printed; the atlas written.
//!
//! `cargo run --release --example quickstart -- LABELS.tif [ATLAS.vtp]`. Without arguments it
//! first writes the library's phantom (an asymmetric doublet at equilibrium, 96 × 96 × 100 voxels, two voxels of medium between cell 1 and the border) to a
//! temporary folder and runs on that. The atlas defaults to `atlas.vtp` next to the labels.

use mechatlas::{
    DwOptions, Field, InferenceRequest, MeshData, MeshGeometry, Mesher, infer, mesh_image, read_labels,
    write_labels, write_mesh,
};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1).map(PathBuf::from);
    let labels = match args.next() {
        Some(path) => path,
        None => {
            let dir = std::env::temp_dir().join(format!("mechatlas-quickstart-{}", std::process::id()));
            std::fs::create_dir_all(&dir)?;
            let phantom = mechatlas::image::phantoms::asymmetric_doublet_general([96, 96, 100], [1.0; 3], 30.0, 22.0, 36.0, 55.0)?;
            write_labels(&dir.join("labels.tif"), &phantom.image, true)?;
            dir.join("labels.tif")
        }
    };
    let atlas = args.next().unwrap_or_else(|| labels.with_file_name("atlas.vtp"));

    let image = read_labels(&labels, None)?; // voxel spacing from the file's metadata
    let meshed = mesh_image(&image, &Mesher::Dw(DwOptions::default()))?;
    let geometry = MeshGeometry::new(&meshed.mesh);
    // Young–Dupré tensions from annulus angles at the voxel scale, variational pressures: what
    // `mechatlas infer` does by default on a label image.
    let request = InferenceRequest::for_label_image(image.spacing());
    let (report, _stage_seconds) = infer(&geometry, &request)?;

    let Some(tensions) = report.tensions.as_ref().and_then(|t| t.first()) else { return Err("no tensions".into()) };
    for (interface, tension) in tensions.values.iter() {
        println!("tension {interface} {tension:.4}");
    }
    if let Some(pressures) = &report.pressures {
        for (cell, pressure) in pressures.values.iter() {
            println!("pressure {cell} {pressure:.4} ({})", pressures.unit);
        }
    }

    // The atlas: the mesh with each triangle's interface tension (0 where undetermined).
    let tension = meshed.mesh.materials().iter().map(|&pair| tensions.get(pair).unwrap_or(0.0)).collect();
    let field = Field::new("tension", 1, tension);
    let data = MeshData { triangle_fields: vec![field], ..MeshData::from_mesh(meshed.mesh.clone()) };
    write_mesh(&atlas, &data)?;
    println!("atlas {}", atlas.display());
    Ok(())
}
