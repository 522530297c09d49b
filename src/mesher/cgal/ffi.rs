//! The cxx bridge to the C++ side (`cpp/`), alone in its file: build.rs reruns (and recompiles
//! all the C++) only when this file or `cpp/` changes, not on edits of the Rust wrapper.

#[cxx::bridge(namespace = "mechatlas_cgal")]
pub(super) mod bridge {
    /// Mesh_3 criteria and options, in world (physical) units. See `CgalParams`.
    struct MeshParamsFfi {
        facet_angle: f64,
        facet_size: f64,
        facet_distance: f64,
        edge_size: f64,
        relative_error_bound: f64,
        seed: u32,
        detect_features: bool,
    }

    /// The surface: `vertices` 3 per vertex (x, y, z), `triangles` 3 per triangle, `labels` 2
    /// per triangle with the normal pointing from the first label into the second.
    struct MeshOutputFfi {
        vertices: Vec<f64>,
        triangles: Vec<u32>,
        labels: Vec<u32>,
        features_used: bool,
        feature_polylines: usize,
        t_image: f64,
        t_features: f64,
        t_domain: f64,
        t_init: f64,
        t_refine: f64,
        t_extract: f64,
    }

    unsafe extern "C++" {
        include!("mechatlas/cpp/bridge.h");

        /// `labels` x fastest over `dims_xyz`; `spacing_xyz` = (vx, vy, vz).
        fn mesh_labeled_image(
            labels: &[u32],
            dims_xyz: [usize; 3],
            spacing_xyz: [f64; 3],
            params: &MeshParamsFfi,
        ) -> Result<MeshOutputFfi>;
        /// 3 coordinates per point in; 4 point indices per finite tetrahedron out.
        fn delaunay3(xyz: &[f64]) -> Result<Vec<u32>>;
        fn cgal_version_string() -> String;
        fn cgal_version_number() -> u64;
        fn feature_detection_available() -> bool;
    }
}
