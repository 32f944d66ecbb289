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

// Returns (faces, neighbours), both (T, 3) int64, faces counter-clockwise.
// faces[t, k] is the input index of vertex k of face t; neighbours[t, k] is the face across
// the edge opposite vertex k, or -1 where that edge is on the convex hull.
// If the points do not span two dimensions, both arrays have zero rows.
static py::tuple regular_triangulation(Doubles xy, Doubles weights) {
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
    std::int64_t n_faces = 0;
    {
        py::gil_scoped_release release;
        rt.insert(points.begin(), points.end());
        if (rt.dimension() == 2) {
            for (auto f = rt.all_faces_begin(); f != rt.all_faces_end(); ++f) f->info() = -1;
            for (auto f = rt.finite_faces_begin(); f != rt.finite_faces_end(); ++f) f->info() = n_faces++;
        }
    }
    Indices faces({n_faces, std::int64_t(3)});
    Indices neighbours({n_faces, std::int64_t(3)});
    auto fv = faces.mutable_unchecked<2>();
    auto fn = neighbours.mutable_unchecked<2>();
    if (n_faces > 0) {
        py::gil_scoped_release release;
        for (auto f = rt.finite_faces_begin(); f != rt.finite_faces_end(); ++f) {
            const auto t = f->info();
            for (int k = 0; k < 3; ++k) {
                fv(t, k) = f->vertex(k)->info();
                fn(t, k) = f->neighbor(k)->info();
            }
        }
    }
    return py::make_tuple(faces, neighbours);
}

PYBIND11_MODULE(_regular, m) {
    m.doc() = "Regular (weighted Delaunay) triangulation of weighted 2D points, through CGAL";
    m.def("regular_triangulation", &regular_triangulation, py::arg("xy"), py::arg("weights"),
          "Regular triangulation of points xy (n, 2) with weights (n,): (faces, neighbours), "
          "each (T, 3) int64; neighbour -1 across a convex-hull edge.");
}
