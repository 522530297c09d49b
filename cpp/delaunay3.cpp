// CGAL Delaunay_triangulation_3 of a point array: the reference the native Delaunay
// (src/delaunay3) is validated against. Its own translation unit: it compiles in parallel
// with Mesh_3 and does not depend on it.

#include "cgal_core.h"

#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Random.h>
#include <CGAL/Triangulation_data_structure_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>
#include <CGAL/version.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace mechatlas_cgal_core {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vb = CGAL::Triangulation_vertex_base_with_info_3<std::uint32_t, K>;
using Cb = CGAL::Delaunay_triangulation_cell_base_3<K>;
using Tds = CGAL::Triangulation_data_structure_3<Vb, Cb>;
using Delaunay = CGAL::Delaunay_triangulation_3<K, Tds>;

// The same oriented tetrahedron written canonically: smallest index first, then the smallest
// of the other three (both moves are even permutations, so the orientation is kept).
std::array<std::uint32_t, 4> canonical(std::array<std::uint32_t, 4> t) {
    const auto m = std::min_element(t.begin(), t.end()) - t.begin();
    // Even permutations moving position m to 0.
    switch (m) {
        case 1: t = {t[1], t[0], t[3], t[2]}; break;
        case 2: t = {t[2], t[3], t[0], t[1]}; break;
        case 3: t = {t[3], t[2], t[1], t[0]}; break;
        default: break;
    }
    // Cyclic rotation of the last three (even) until the smallest of them is second.
    while (t[1] > t[2] || t[1] > t[3]) t = {t[0], t[2], t[3], t[1]};
    return t;
}

}  // namespace

std::vector<std::uint32_t> delaunay3(const double* xyz, std::size_t n) {
    if (n > 0 && xyz == nullptr) throw std::invalid_argument("null point array");
    if (n >= std::size_t(UINT32_MAX)) throw std::invalid_argument("at most 2^32 - 1 points are supported");
    for (std::size_t i = 0; i < 3 * n; ++i)
        if (!std::isfinite(xyz[i])) throw std::invalid_argument("point coordinates must be finite");

    // Exact duplicates collapse to one vertex; keep the smallest index of each, so that the
    // answer does not depend on CGAL's insertion order.
    std::vector<std::uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    auto coords = [&](std::uint32_t i) { return std::make_tuple(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]); };
    std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return coords(a) < coords(b); });
    std::vector<std::pair<K::Point_3, std::uint32_t>> points;
    points.reserve(n);
    for (std::size_t r = 0; r < n; ++r) {
        const std::uint32_t i = order[r];
        if (r > 0 && coords(order[r - 1]) == coords(i)) continue;
        points.emplace_back(K::Point_3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]), i);
    }

    // Range insertion spatially sorts with a random shuffle drawn from the default generator.
    CGAL::get_default_random() = CGAL::Random(0);
    const Delaunay dt(points.begin(), points.end());

    std::vector<std::array<std::uint32_t, 4>> tets;
    if (dt.dimension() == 3) {
        tets.reserve(dt.number_of_finite_cells());
        for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c)
            tets.push_back(canonical({c->vertex(0)->info(), c->vertex(1)->info(), c->vertex(2)->info(),
                                      c->vertex(3)->info()}));
    }
    std::sort(tets.begin(), tets.end());
    std::vector<std::uint32_t> out;
    out.reserve(4 * tets.size());
    for (const auto& t : tets) out.insert(out.end(), t.begin(), t.end());
    return out;
}

std::string cgal_version_string() { return CGAL_VERSION_STR; }
std::uint64_t cgal_version_number() { return CGAL_VERSION_NR; }

}  // namespace mechatlas_cgal_core
