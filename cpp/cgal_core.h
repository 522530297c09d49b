// Plain C++ interface of the CGAL baseline (no cxx types), so that the two heavy CGAL
// translation units (mesh3.cpp, delaunay3.cpp) do not depend on the generated bridge and
// compile in parallel. bridge.cpp converts to and from the Rust types.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace mechatlas_cgal_core {

// A labelled image, x fastest: label(x, y, z) = labels[x + nx * (y + ny * z)], voxel
// (x, y, z) centred at world (x * vx, y * vy, z * vz). Labels must fit in an int.
struct LabeledImageRequest {
    const std::uint32_t* labels;
    std::size_t nx, ny, nz;
    double vx, vy, vz;
    // Mesh_criteria_3 (world units; angle in degrees; 0 disables a criterion).
    double facet_angle, facet_size, facet_distance;
    // Size bound of the protected junction polylines (used only with features).
    double edge_size;
    // Bisection tolerance relative to the domain's bounding-box diagonal.
    double relative_error_bound;
    std::uint32_t seed;
    bool detect_features;
};

struct LabeledImageResult {
    std::vector<double> xyz;         // 3 per vertex, world units
    std::vector<std::uint32_t> tri;  // 3 per triangle; normal (x1-x0)x(x2-x0) points from lab[2t] into lab[2t+1]
    std::vector<std::uint32_t> lab;  // 2 per triangle
    bool features_used = false;
    std::size_t feature_polylines = 0;
    double t_image = 0, t_features = 0, t_domain = 0, t_init = 0, t_refine = 0, t_extract = 0;  // CPU-clock seconds
};

// Throws std::exception (std::invalid_argument, CGAL::Failure_exception, ...) on failure.
LabeledImageResult mesh_labeled_image(const LabeledImageRequest& request);

// Finite tetrahedra of the Delaunay triangulation of xyz (3 per point), as 4 indices each,
// positively oriented, canonically ordered and sorted. Duplicate points: the smallest index.
std::vector<std::uint32_t> delaunay3(const double* xyz, std::size_t n_points);

bool feature_detection_available();
std::string cgal_version_string();
std::uint64_t cgal_version_number();

}  // namespace mechatlas_cgal_core
