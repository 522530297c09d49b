// The cxx bridge glue: copies between Rust types and the plain C++ core (cgal_core.h).
// No CGAL headers here, so this file compiles in a second. Exceptions thrown by the core
// propagate to cxx, which turns them into Rust `Err`s.

#include "mechatlas/src/mesher/cgal/ffi.rs.h"
#include "cgal_core.h"

#include <stdexcept>

namespace mechatlas_cgal {

namespace core = mechatlas_cgal_core;

MeshOutputFfi mesh_labeled_image(rust::Slice<const std::uint32_t> labels, std::array<std::size_t, 3> dims,
                                 std::array<double, 3> spacing, const MeshParamsFfi& p) {
    const std::size_t nx = dims[0], ny = dims[1], nz = dims[2];
    if (nx == 0 || ny == 0 || nz == 0 || labels.size() / nx / ny != nz || labels.size() % (nx * ny) != 0)
        throw std::invalid_argument("label buffer length does not match the image dimensions");
    core::LabeledImageRequest r{};
    r.labels = labels.data();
    r.nx = nx; r.ny = ny; r.nz = nz;
    r.vx = spacing[0]; r.vy = spacing[1]; r.vz = spacing[2];
    r.facet_angle = p.facet_angle;
    r.facet_size = p.facet_size;
    r.facet_distance = p.facet_distance;
    r.edge_size = p.edge_size;
    r.relative_error_bound = p.relative_error_bound;
    r.seed = p.seed;
    r.detect_features = p.detect_features;
    core::LabeledImageResult res = core::mesh_labeled_image(r);

    MeshOutputFfi out;
    out.vertices.reserve(res.xyz.size());
    for (double v : res.xyz) out.vertices.push_back(v);
    out.triangles.reserve(res.tri.size());
    for (std::uint32_t v : res.tri) out.triangles.push_back(v);
    out.labels.reserve(res.lab.size());
    for (std::uint32_t v : res.lab) out.labels.push_back(v);
    out.features_used = res.features_used;
    out.feature_polylines = res.feature_polylines;
    out.t_image = res.t_image;
    out.t_features = res.t_features;
    out.t_domain = res.t_domain;
    out.t_init = res.t_init;
    out.t_refine = res.t_refine;
    out.t_extract = res.t_extract;
    return out;
}

rust::Vec<std::uint32_t> delaunay3(rust::Slice<const double> xyz) {
    if (xyz.size() % 3 != 0) throw std::invalid_argument("point buffer length is not a multiple of 3");
    const std::vector<std::uint32_t> tets = core::delaunay3(xyz.data(), xyz.size() / 3);
    rust::Vec<std::uint32_t> out;
    out.reserve(tets.size());
    for (std::uint32_t v : tets) out.push_back(v);
    return out;
}

rust::String cgal_version_string() { return rust::String(core::cgal_version_string()); }
std::uint64_t cgal_version_number() { return core::cgal_version_number(); }
bool feature_detection_available() { return core::feature_detection_available(); }

}  // namespace mechatlas_cgal
