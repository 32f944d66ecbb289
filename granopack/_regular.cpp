// The regular (weighted Delaunay) triangulation of weighted 2D points, through CGAL.
//
// The dual of a regular triangulation with weights w_i = r_i^2 is the Laguerre (power)
// diagram of the disks. CGAL's Epick kernel evaluates every predicate exactly (filtered
// interval arithmetic with an exact fallback), so cocircular and collinear input is
// handled without special cases; points whose power cell is empty are "hidden" and simply
// do not appear in any face. Everything geometric beyond the combinatorics is done in
// NumPy by granopack.tessellation.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Regular_triangulation_2.h>
#include <CGAL/Regular_triangulation_face_base_2.h>
#include <CGAL/Regular_triangulation_vertex_base_2.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

namespace py = pybind11;

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vbb = CGAL::Regular_triangulation_vertex_base_2<K>;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<std::int64_t, K, Vbb>;
using Fbb = CGAL::Regular_triangulation_face_base_2<K>;
using Fb = CGAL::Triangulation_face_base_with_info_2<std::int64_t, K, Fbb>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using RT = CGAL::Regular_triangulation_2<K, Tds>;
using WP = K::Weighted_point_2;
using P = K::Point_2;

using Doubles = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Indices = py::array_t<std::int64_t>;

// The faces and edges around the first `n_primary` points (the originals; the rest are images).
// Returns (faces, edges):
//   faces (F, 3) int64: the finite faces with at least one primary corner, counter-clockwise,
//     as input indices;
//   edges (E, 4) int64: every edge with at least one primary endpoint, once, as
//     (u, v, f, g) where f and g index `faces` for the faces on either side, -1 for an
//     infinite face (the edge is on the convex hull).
// Hidden points (empty power cells) appear in neither. If the points do not span two
// dimensions, both arrays have zero rows.
static py::tuple regular_triangulation(Doubles xy, Doubles weights, std::int64_t n_primary) {
    if (xy.ndim() != 2 || xy.shape(1) != 2) throw std::invalid_argument("xy must have shape (n, 2)");
    const auto n = xy.shape(0);
    if (weights.ndim() != 1 || weights.shape(0) != n)
        throw std::invalid_argument("weights must have shape (n,) matching xy");
    auto c = xy.unchecked<2>();
    auto w = weights.unchecked<1>();
    std::vector<std::pair<WP, std::int64_t>> points;
    points.reserve(static_cast<size_t>(n));
    for (py::ssize_t i = 0; i < n; ++i) points.emplace_back(WP(P(c(i, 0), c(i, 1)), w(i)), i);

    RT rt;
    std::vector<std::int64_t> face_rows, edge_rows;
    {
        py::gil_scoped_release release;
        rt.insert(points.begin(), points.end());
        if (rt.dimension() == 2) {
            std::int64_t n_faces = 0;
            for (auto f = rt.all_faces_begin(); f != rt.all_faces_end(); ++f) {
                f->info() = -1;
                if (rt.is_infinite(f)) continue;
                const auto a = f->vertex(0)->info(), b = f->vertex(1)->info(), d = f->vertex(2)->info();
                if (a < n_primary || b < n_primary || d < n_primary) {
                    f->info() = n_faces++;
                    face_rows.insert(face_rows.end(), {a, b, d});
                }
            }
            // Each edge once, from the face with the lower number (or the finite one), in face
            // order: CGAL's own edge iterator picks the side by face address, which would make
            // the order, and so the rounding of the areas, differ from one call to the next.
            for (auto f = rt.finite_faces_begin(); f != rt.finite_faces_end(); ++f) {
                if (f->info() < 0) continue;
                for (int k = 0; k < 3; ++k) {
                    const auto u = f->vertex(RT::cw(k))->info();
                    const auto v = f->vertex(RT::ccw(k))->info();
                    if (u >= n_primary && v >= n_primary) continue;
                    const auto g = f->neighbor(k)->info();
                    if (g >= 0 && g < f->info()) continue;
                    edge_rows.insert(edge_rows.end(), {u, v, f->info(), g});
                }
            }
        }
    }
    const auto n_faces = static_cast<std::int64_t>(face_rows.size() / 3);
    const auto n_edges = static_cast<std::int64_t>(edge_rows.size() / 4);
    Indices faces({n_faces, std::int64_t(3)});
    Indices edges({n_edges, std::int64_t(4)});
    std::copy(face_rows.begin(), face_rows.end(), faces.mutable_data());
    std::copy(edge_rows.begin(), edge_rows.end(), edges.mutable_data());
    return py::make_tuple(faces, edges);
}

PYBIND11_MODULE(_regular, m) {
    m.doc() = "Regular (weighted Delaunay) triangulation of weighted 2D points, through CGAL";
    m.def("regular_triangulation", &regular_triangulation, py::arg("xy"), py::arg("weights"),
          py::arg("n_primary"),
          "Regular triangulation of points xy (n, 2) with weights (n,), restricted to the "
          "first n_primary points: (faces (F, 3), edges (E, 4) as u, v, face, face; -1 = infinite).");
}
