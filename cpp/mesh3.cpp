// CGAL Mesh_3 on a labelled image held in memory: the multimaterial surface made of the
// facets between tetrahedra of different subdomains (SN §A.2 baseline).
//
// Recipe (measured in shared/notes/cgal-baseline.md):
// - the image is copied into a CGAL _image padded by one voxel of label 0, so that cells
//   touching the image border keep their last half voxel; the padding shift is undone on output;
// - initial points come from initialize_triangulation_from_labeled_image, which seeds every
//   connected component (plain make_mesh_3 loses small disjoint cells), then refine_mesh_3;
// - with CGAL >= 5.6 and features requested, the junction polylines found by
//   Detect_features_in_image are protected;
// - Sequential_tag, no perturb / exude (clock-limited, hence non-deterministic), and both
//   CGAL::get_default_random() and the domain's generator seeded: bit-identical output;
// - each facet's labels come from its two cells' subdomain indices (0 outside the complex),
//   never from surface_patch_index (unordered and wrong near junctions).

#include "cgal_core.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Image_3.h>
#include <CGAL/ImageIO.h>
#include <CGAL/Labeled_mesh_domain_3.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/Random.h>
#include <CGAL/make_mesh_3.h>
#include <CGAL/refine_mesh_3.h>
#include <CGAL/version.h>
#include <CGAL/Mesh_3/initialize_triangulation_from_labeled_image.h>

#if CGAL_VERSION_NR >= CGAL_VERSION_NUMBER(5, 6, 0)
#define MECHATLAS_CGAL_FEATURES 1
#include <CGAL/Mesh_3/Detect_features_in_image.h>
#include <CGAL/Mesh_domain_with_polyline_features_3.h>
#endif

#include <chrono>
#include <climits>
#include <cmath>
#include <cstring>
#include <iostream>
#include <mutex>
#include <stdexcept>
#include <streambuf>
#include <unordered_map>

namespace mechatlas_cgal_core {
namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Image_domain = CGAL::Labeled_mesh_domain_3<K>;
#ifdef MECHATLAS_CGAL_FEATURES
// One domain type whether or not features are detected (an empty feature list when off), so
// that the meshing code is instantiated once.
using Mesh_domain = CGAL::Mesh_domain_with_polyline_features_3<Image_domain>;
using Tr = CGAL::Mesh_triangulation_3<Mesh_domain, CGAL::Default, CGAL::Sequential_tag>::type;
using C3t3 = CGAL::Mesh_complex_3_in_triangulation_3<Tr, Mesh_domain::Corner_index, Mesh_domain::Curve_index>;
#else
using Mesh_domain = Image_domain;
using Tr = CGAL::Mesh_triangulation_3<Mesh_domain, CGAL::Default, CGAL::Sequential_tag>::type;
using C3t3 = CGAL::Mesh_complex_3_in_triangulation_3<Tr>;
#endif
using Criteria = CGAL::Mesh_criteria_3<Tr>;
using Word = std::uint32_t;

namespace params = CGAL::parameters;

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A stateless sink: safe to write to from several threads at once.
class NullBuffer : public std::streambuf {
  protected:
    int overflow(int c) override { return traits_type::not_eof(c); }
    std::streamsize xsputn(const char*, std::streamsize n) override { return n; }
};

// CGAL's image initialisation and feature detection print progress to std::cout. The
// redirection is process-wide, so it is reference-counted: the first caller installs the
// sink, the last one restores the original buffer; concurrent meshing calls stay possible.
class SilenceStdout {
  public:
    SilenceStdout() {
        std::lock_guard<std::mutex> lock(mutex());
        if (depth()++ == 0) saved() = std::cout.rdbuf(&sink());
    }
    ~SilenceStdout() {
        std::lock_guard<std::mutex> lock(mutex());
        if (--depth() == 0) std::cout.rdbuf(saved());
    }
    SilenceStdout(const SilenceStdout&) = delete;
    SilenceStdout& operator=(const SilenceStdout&) = delete;

  private:
    static std::mutex& mutex() { static std::mutex m; return m; }
    static int& depth() { static int d = 0; return d; }
    static std::streambuf*& saved() { static std::streambuf* s = nullptr; return s; }
    static NullBuffer& sink() { static NullBuffer b; return b; }
};

// The request's image padded by one voxel of label 0 on every side. CGAL's labelled function
// takes `value_outside` beyond the outermost voxel centres, which would cut half a voxel off
// cells touching the border. The origin stays at 0 (tx is a float field): world coordinates
// are shifted back by one voxel on output.
CGAL::Image_3 padded_image(const LabeledImageRequest& r) {
    const std::size_t px = r.nx + 2, py = r.ny + 2, pz = r.nz + 2;
    _image* im = ::_createImage(px, py, pz, 1, r.vx, r.vy, r.vz, sizeof(Word), WK_FIXED, SGN_UNSIGNED);
    if (im == nullptr || im->data == nullptr) throw std::bad_alloc();
    Word* out = static_cast<Word*>(im->data);
    std::memset(out, 0, px * py * pz * sizeof(Word));
    for (std::size_t z = 0; z < r.nz; ++z)
        for (std::size_t y = 0; y < r.ny; ++y)
            std::memcpy(out + 1 + px * ((y + 1) + py * (z + 1)), r.labels + r.nx * (y + r.ny * z),
                        r.nx * sizeof(Word));
    im->tx = im->ty = im->tz = 0.f;
    return CGAL::Image_3(im);  // owns im
}

void check_request(const LabeledImageRequest& r) {
    if (r.labels == nullptr || r.nx == 0 || r.ny == 0 || r.nz == 0)
        throw std::invalid_argument("empty image: every dimension must be at least 1 voxel");
    for (double v : {r.vx, r.vy, r.vz})
        if (!(v > 0) || !std::isfinite(v)) throw std::invalid_argument("voxel spacing must be finite and > 0");
    if (!(r.facet_size > 0) || !(r.facet_distance > 0) || !(r.facet_angle >= 0) || !(r.relative_error_bound > 0))
        throw std::invalid_argument("facet size, facet distance and error bound must be > 0, facet angle >= 0");
    const std::size_t n = r.nx * r.ny * r.nz;
    for (std::size_t i = 0; i < n; ++i)
        if (r.labels[i] > static_cast<std::uint32_t>(INT_MAX))
            throw std::invalid_argument("labels above 2147483647 cannot be CGAL subdomain indices");
}

Criteria make_criteria(const LabeledImageRequest& r) {
#if CGAL_VERSION_NR >= CGAL_VERSION_NUMBER(5, 6, 0)
    return Criteria(params::facet_angle(r.facet_angle)
                        .facet_size(r.facet_size)
                        .facet_distance(r.facet_distance)
                        .edge_size(r.edge_size)
                        .cell_radius_edge_ratio(0)
                        .cell_size(0));
#else
    return Criteria(params::facet_angle = r.facet_angle, params::facet_size = r.facet_size,
                    params::facet_distance = r.facet_distance, params::edge_size = r.edge_size,
                    params::cell_radius_edge_ratio = 0, params::cell_size = 0);
#endif
}

// Facets of the complex → vertices (compact, in order of first use) and labelled triangles.
void extract_surface(const C3t3& c3t3, const LabeledImageRequest& r, LabeledImageResult& out) {
    const Tr& tr = c3t3.triangulation();
    auto point_of = tr.geom_traits().construct_point_3_object();
    std::unordered_map<Tr::Vertex_handle, std::uint32_t> index;
    index.reserve(2 * c3t3.number_of_facets_in_complex() + 16);
    out.tri.reserve(3 * c3t3.number_of_facets_in_complex());
    out.lab.reserve(2 * c3t3.number_of_facets_in_complex());
    auto label_of = [&](Tr::Cell_handle c) -> std::uint32_t {
        return c3t3.is_in_complex(c) ? static_cast<std::uint32_t>(c3t3.subdomain_index(c)) : 0u;
    };
    for (auto f = c3t3.facets_in_complex_begin(); f != c3t3.facets_in_complex_end(); ++f) {
        const Tr::Cell_handle c = f->first;
        const int i = f->second;
        const Tr::Cell_handle n = c->neighbor(i);
        const std::uint32_t lc = label_of(c), ln = label_of(n);
        if (lc == ln) continue;  // cannot happen for a labelled domain; never emit a non-interface
        std::uint32_t v[3];
        for (int k = 0; k < 3; ++k) {
            const Tr::Vertex_handle vh = c->vertex(Tr::vertex_triple_index(i, k));
            auto it = index.find(vh);
            if (it == index.end()) {
                it = index.emplace(vh, static_cast<std::uint32_t>(out.xyz.size() / 3)).first;
                const auto p = point_of(tr.point(vh));
                // undo the one-voxel padding shift
                out.xyz.push_back(CGAL::to_double(p.x()) - r.vx);
                out.xyz.push_back(CGAL::to_double(p.y()) - r.vy);
                out.xyz.push_back(CGAL::to_double(p.z()) - r.vz);
            }
            v[k] = it->second;
        }
        // In vertex_triple_index order the right-hand normal points into c: from n into c.
        out.tri.insert(out.tri.end(), {v[0], v[1], v[2]});
        out.lab.insert(out.lab.end(), {ln, lc});
    }
}

}  // namespace

LabeledImageResult mesh_labeled_image(const LabeledImageRequest& r) {
    check_request(r);
    SilenceStdout silence;
    LabeledImageResult out;
    auto t0 = std::chrono::steady_clock::now();

    // Every random draw of the call (rays of the image initialisation, the domain's
    // bisection generator) comes from the seed: bit-identical output across runs.
    CGAL::get_default_random() = CGAL::Random(r.seed);
    CGAL::Random rng(r.seed);

    CGAL::Image_3 image = padded_image(r);
    out.t_image = seconds_since(t0);

#ifdef MECHATLAS_CGAL_FEATURES
    t0 = std::chrono::steady_clock::now();
    std::vector<std::vector<K::Point_3>> polylines;
    if (r.detect_features) polylines = CGAL::Mesh_3::Detect_features_in_image().operator()<K::Point_3>(image);
    out.feature_polylines = polylines.size();
    out.features_used = r.detect_features;
    out.t_features = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    Mesh_domain domain = Image_domain::create_labeled_image_mesh_domain(
        image, params::input_features(polylines)
                   .value_outside(0)
                   .relative_error_bound(r.relative_error_bound)
                   .p_rng(&rng));
#else
    t0 = std::chrono::steady_clock::now();
    Mesh_domain domain = Image_domain::create_labeled_image_mesh_domain(
        image, params::value_outside = 0, params::relative_error_bound = r.relative_error_bound,
        params::p_rng = &rng);
#endif
    out.t_domain = seconds_since(t0);

    const Criteria criteria = make_criteria(r);
    C3t3 c3t3;
    t0 = std::chrono::steady_clock::now();
    initialize_triangulation_from_labeled_image(c3t3, domain, image, criteria, Word(),
                                                /*protect_features=*/out.feature_polylines > 0);
    out.t_init = seconds_since(t0);

    t0 = std::chrono::steady_clock::now();
#if CGAL_VERSION_NR >= CGAL_VERSION_NUMBER(5, 6, 0)
    CGAL::refine_mesh_3(c3t3, domain, criteria, params::no_perturb().no_exude());
#else
    CGAL::refine_mesh_3(c3t3, domain, criteria, params::no_perturb(), params::no_exude());
#endif
    out.t_refine = seconds_since(t0);

    t0 = std::chrono::steady_clock::now();
    extract_surface(c3t3, r, out);
    out.t_extract = seconds_since(t0);
    return out;
}

bool feature_detection_available() {
#ifdef MECHATLAS_CGAL_FEATURES
    return true;
#else
    return false;
#endif
}

}  // namespace mechatlas_cgal_core
