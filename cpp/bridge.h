// Declarations of the functions the cxx bridge (src/mesher/cgal/ffi.rs) calls.
#pragma once

#include "rust/cxx.h"

#include <array>
#include <cstddef>
#include <cstdint>

namespace mechatlas_cgal {

struct MeshParamsFfi;
struct MeshOutputFfi;

MeshOutputFfi mesh_labeled_image(rust::Slice<const std::uint32_t> labels, std::array<std::size_t, 3> dims_xyz,
                                 std::array<double, 3> spacing_xyz, const MeshParamsFfi& params);
rust::Vec<std::uint32_t> delaunay3(rust::Slice<const double> xyz);
rust::String cgal_version_string();
std::uint64_t cgal_version_number();
bool feature_detection_available();

}  // namespace mechatlas_cgal
