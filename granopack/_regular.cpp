// The regular (weighted Delaunay) triangulation of weighted 2D points through CGAL, and the
// Laguerre cells of one strip computed from it.
//
// The dual of a regular triangulation with weights w_i = r_i^2 is the Laguerre (power)
// diagram of the disks. CGAL's Epick kernel evaluates every predicate exactly (filtered
// interval arithmetic with an exact fallback), so cocircular and collinear input is
// handled without special cases; points whose power cell is empty are "hidden" and simply
// do not appear in any face.
//
// strip_cells is the compiled path of granopack.tessellation: the triangulation, the power
// centres and their margin check, the cell areas, the cell corners and the neighbour pairs of
// one strip, in one call without the GIL. Its arithmetic is, operation for operation and in the
// same order, that of the NumPy path granopack.tessellation._strip_cells_numpy (the fallback of
// an install without this module, fed by the qhull triangulation, and the oracle of
// tests/test_tessellation_compiled.py, which feeds it CGAL's own faces and edges and requires the
// results to be bitwise equal). Every floating-point result is computed from the points in a
// canonical order (a face from its lexicographically lowest corner, an edge from its lower end,
// a cell's area summed over its neighbours in their lexicographic order), so it depends on the
// points only, never on which strip, how many threads or which image margin produced it.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Regular_triangulation_2.h>
#include <CGAL/Regular_triangulation_face_base_2.h>
#include <CGAL/Regular_triangulation_vertex_base_2.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/spatial_sort.h>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <thread>
#include <utility>
#include <vector>

namespace py = pybind11;

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using WP = K::Weighted_point_2;
using P = K::Point_2;

// CGAL 5.5's Epick filters the 2D power test with interval arithmetic only (no static filter,
// unlike its in-circle test): every call switches the FPU's rounding mode. This is that
// predicate with a semi-static filter in front: the determinant of CGAL's
// power_side_of_oriented_power_circleC2 (the 3 x 3 determinant of p, q, r translated by t,
// lifted to x^2 + y^2 - w + w_t) in double, whose sign is returned when it exceeds a bound on
// its rounding error, else CGAL's exact predicate decides. The bound: with u = 2^-53 and the
// permanent P = sum over rows of (dx^2 + dy^2 + |w - w_t|) (|minor products|), the computed
// determinant is within 12 u P of the exact one (5 u from a lift, 4 u from a minor, 1 u from
// their product, 2 u from the two sums); 36 u P is used. A permanent below 1e-150, NaN, or a
// coordinate difference of 1e50 or more, or a weight difference of 1e100 or more goes to the exact
// predicate: below the first an underflow could matter, beyond the second an underflow's
// absolute error (< 1e-323) could be multiplied by more than 1e100. The sign is CGAL's whenever
// returned, so the triangulation is the same, face for face.
struct Filtered_power_side {
    using result_type = CGAL::Oriented_side;
    K::Power_side_of_oriented_power_circle_2 exact;

    CGAL::Oriented_side operator()(const WP& p, const WP& q, const WP& r, const WP& t) const {
        const double tx = t.x(), ty = t.y(), tw = t.weight();
        const double px = p.x() - tx, py = p.y() - ty, pw = p.weight() - tw;
        const double qx = q.x() - tx, qy = q.y() - ty, qw = q.weight() - tw;
        const double rx = r.x() - tx, ry = r.y() - ty, rw = r.weight() - tw;
        const double pz = (px * px + py * py) - pw, qz = (qx * qx + qy * qy) - qw, rz = (rx * rx + ry * ry) - rw;
        const double a = qx * ry, b = qy * rx, c = px * ry, d = py * rx, e = px * qy, f = py * qx;
        const double det = pz * (a - b) - qz * (c - d) + rz * (e - f);
        const double perm = (px * px + py * py + std::fabs(pw)) * (std::fabs(a) + std::fabs(b)) +
                            (qx * qx + qy * qy + std::fabs(qw)) * (std::fabs(c) + std::fabs(d)) +
                            (rx * rx + ry * ry + std::fabs(rw)) * (std::fabs(e) + std::fabs(f));
        const double far = std::max({std::fabs(px), std::fabs(py), std::fabs(qx), std::fabs(qy), std::fabs(rx),
                                     std::fabs(ry)});
        const double heavy = std::max({std::fabs(pw), std::fabs(qw), std::fabs(rw)});
        if (perm > 1e-150 && far < 1e50 && heavy < 1e100) {  // no underflow can matter, no overflow can happen
            const double bound = 4e-15 * perm;
            if (det > bound) return CGAL::ON_POSITIVE_SIDE;
            if (det < -bound) return CGAL::ON_NEGATIVE_SIDE;
        }
        return exact(p, q, r, t);
    }
    CGAL::Oriented_side operator()(const WP& p, const WP& q, const WP& t) const { return exact(p, q, t); }
    CGAL::Oriented_side operator()(const WP& p, const WP& t) const { return exact(p, t); }
};

// The kernel with that predicate.
struct Gt : K {
    using Power_side_of_oriented_power_circle_2 = Filtered_power_side;
    Filtered_power_side power_side_of_oriented_power_circle_2_object() const { return {}; }
};

using Vbb = CGAL::Regular_triangulation_vertex_base_2<Gt>;
using Vb = CGAL::Triangulation_vertex_base_with_info_2<std::int32_t, Gt, Vbb>;
using Fbb = CGAL::Regular_triangulation_face_base_2<Gt>;
using Fb = CGAL::Triangulation_face_base_with_info_2<std::int32_t, Gt, Fbb>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using RT = CGAL::Regular_triangulation_2<Gt, Tds>;

using Doubles = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Int64s = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;
using Int32s = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;
using Bools = py::array_t<bool, py::array::c_style | py::array::forcecast>;

namespace {

// A NumPy array owning a vector's buffer (no copy).
template <class T>
py::array_t<T> to_array(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
    auto* owned = new std::vector<T>(std::move(values));
    if (owned->empty()) owned->reserve(1);  // a buffer, even for zero rows
    py::capsule owner(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
    return py::array_t<T>(shape, owned->data(), owner);
}

// The faces (F x 3, counter-clockwise) and edges (E x 4: u, v, face, face or -1 on the hull)
// of the triangulation around its first n_primary points (vertex info = row), in a fixed order:
// faces in CGAL's face order, each edge once from its lower-numbered face (CGAL's own edge
// iterator picks the side by face address, which would vary from one call to the next).
template <class I>
void faces_and_edges(RT& rt, std::int64_t n_primary, std::vector<I>& faces, std::vector<I>& edges) {
    if (rt.dimension() != 2) return;
    faces.reserve(3 * 2 * rt.number_of_vertices());  // at most 2 V faces, 3 V edges (Euler)
    edges.reserve(4 * 3 * rt.number_of_vertices());
    I n_faces = 0;
    for (auto f = rt.all_faces_begin(); f != rt.all_faces_end(); ++f) {
        f->info() = -1;
        if (rt.is_infinite(f)) continue;
        const I a = f->vertex(0)->info(), b = f->vertex(1)->info(), d = f->vertex(2)->info();
        if (a < n_primary || b < n_primary || d < n_primary) {
            f->info() = static_cast<std::int32_t>(n_faces++);
            faces.insert(faces.end(), {a, b, d});
        }
    }
    for (auto f = rt.finite_faces_begin(); f != rt.finite_faces_end(); ++f) {
        if (f->info() < 0) continue;
        for (int k = 0; k < 3; ++k) {
            const I u = f->vertex(RT::cw(k))->info();
            const I v = f->vertex(RT::ccw(k))->info();
            if (u >= n_primary && v >= n_primary) continue;
            const I g = f->neighbor(k)->info();
            if (g >= 0 && g < f->info()) continue;
            edges.insert(edges.end(), {u, v, static_cast<I>(f->info()), g});
        }
    }
}

#if defined(__GLIBC__)
// From this many points up a strip's freed triangulation is handed back to the system.
constexpr std::int64_t TRIM_FROM = 1 << 16;
#endif

// A point to insert, k its number; and the traits that spatially sort them.
struct Item {
    double x, y, w;
    std::int32_t k;
};
struct Item_traits {
    using Point_2 = Item;
    struct Compute_x_2 { double operator()(const Item& a) const { return a.x; } };
    struct Compute_y_2 { double operator()(const Item& a) const { return a.y; } };
    struct Less_x_2 { bool operator()(const Item& a, const Item& b) const { return a.x < b.x; } };
    struct Less_y_2 { bool operator()(const Item& a, const Item& b) const { return a.y < b.y; } };
    Compute_x_2 compute_x_2_object() const { return {}; }
    Compute_y_2 compute_y_2_object() const { return {}; }
    Less_x_2 less_x_2_object() const { return {}; }
    Less_y_2 less_y_2_object() const { return {}; }
};

// Inserts the points rows[0..m) (0..m without rows) of xy, w into rt, vertex info = k: CGAL's
// range insert (a biased randomised insertion order along a Hilbert curve, each point located
// from the last one's face), with the Hilbert curve cut at the middle of each box rather than
// at the median point (no selection pass).
void triangulate(RT& rt, const double* xy, const double* w, const std::int64_t* rows, std::int64_t m) {
    std::vector<Item> points(static_cast<size_t>(m));
    for (std::int64_t k = 0; k < m; ++k) {
        const auto r = rows ? rows[k] : k;
        points[k] = {xy[2 * r], xy[2 * r + 1], w[r], static_cast<std::int32_t>(k)};
    }
    CGAL::spatial_sort(points.begin(), points.end(), Item_traits(), CGAL::Hilbert_sort_middle_policy());
    RT::Face_handle hint;
    for (const auto& item : points) {
        const auto v = rt.insert(WP(P(item.x, item.y), item.w), hint);
        if (v != RT::Vertex_handle()) {  // not hidden at its insertion
            v->info() = item.k;
            hint = v->face();
        }
    }
}

// Points of the strip: row k of the strip is row rows[k] of the caller's arrays.
struct Points {
    const double* xy;
    const double* w;
    const std::int64_t* rows;  // nullptr: the identity
    double x(std::int64_t k) const { return xy[2 * row(k)]; }
    double y(std::int64_t k) const { return xy[2 * row(k) + 1]; }
    double weight(std::int64_t k) const { return w[row(k)]; }
    std::int64_t row(std::int64_t k) const { return rows ? rows[k] : k; }
    bool lower(std::int64_t a, std::int64_t b) const {  // lexicographic (x, y)
        return x(a) < x(b) || (x(a) == x(b) && y(a) < y(b));
    }
};

struct Cells {
    std::vector<double> areas;       // (n,)
    std::vector<std::int32_t> u, v;  // (E,) the edges, u the lexicographically lower end
    std::vector<double> length;      // (E,)
    std::vector<double> centres;     // (F, 2)
    std::vector<std::int32_t> corners;  // (K, 2) (face, corner < n), grouped by corner, stable
};

// Areas, edges, centres and corners of the first n points, or false if a face may be wrong:
// granopack.tessellation._cells, the same operations in the same order.
template <class I>
bool cells_of(const Points& p, const I* faces, std::int64_t n_faces, const I* edges, std::int64_t n_edges,
              std::int64_t n, const double lo[2], const double hi[2], double r_max, Cells& out) {
    if (n_faces == 0) return false;
    for (std::int64_t e = 0; e < n_edges; ++e)
        if (edges[4 * e + 2] < 0 || edges[4 * e + 3] < 0) return false;  // a point on the hull
    const double scale = std::max(hi[0] - lo[0], hi[1] - lo[1]) * std::max(hi[0] - lo[0], hi[1] - lo[1]);
    out.centres.resize(static_cast<size_t>(2 * n_faces));
    for (std::int64_t f = 0; f < n_faces; ++f) {
        I c0 = faces[3 * f], c1 = faces[3 * f + 1], c2 = faces[3 * f + 2];
        // rotate (keeping the orientation) so that the lowest corner comes first
        if (p.lower(c1, c0) && !p.lower(c2, c1)) {
            std::swap(c0, c1);
            std::swap(c1, c2);
        } else if (p.lower(c2, c0) && p.lower(c2, c1)) {
            std::swap(c0, c2);
            std::swap(c1, c2);
        }
        const double ax = p.x(c0), ay = p.y(c0), wa = p.weight(c0);
        const double bx = p.x(c1) - ax, by = p.y(c1) - ay;
        const double cx = p.x(c2) - ax, cy = p.y(c2) - ay;
        const double rb = 0.5 * ((bx * bx + by * by) - p.weight(c1) + wa);
        const double rc = 0.5 * ((cx * cx + cy * cy) - p.weight(c2) + wa);
        const double det = bx * cy - by * cx;
        const double lx = (rb * cy - rc * by) / det, ly = (bx * rc - cx * rb) / det;
        const double x = ax + lx, y = ay + ly;
        const double rho2 = (lx * lx + ly * ly) - wa;  // squared radius of the orthogonal circle
        const double depth = std::min(std::min(x - lo[0], hi[0] - x), std::min(y - lo[1], hi[1] - y));
        // A left-out point lies outside [lo, hi]: its power distance from the centre is at
        // least depth^2 - r_max^2, which must not undercut rho^2 (else the face may be wrong).
        if (!(depth > 0 && depth * depth - r_max * r_max >= std::max(rho2, 0.0) * (1 + 1e-9) + 1e-14 * scale))
            return false;
        out.centres[2 * f] = x;
        out.centres[2 * f + 1] = y;
    }
    // each edge from its lower end; its area contributions to the primary ends
    out.u.resize(static_cast<size_t>(n_edges));
    out.v.resize(static_cast<size_t>(n_edges));
    out.length.resize(static_cast<size_t>(n_edges));
    std::vector<std::int64_t> count(static_cast<size_t>(n) + 1, 0);
    for (std::int64_t e = 0; e < n_edges; ++e) {
        I u = edges[4 * e], v = edges[4 * e + 1];
        if (p.lower(v, u)) std::swap(u, v);
        out.u[e] = static_cast<std::int32_t>(u);
        out.v[e] = static_cast<std::int32_t>(v);
        const double* cf = &out.centres[2 * edges[4 * e + 2]];
        const double* cg = &out.centres[2 * edges[4 * e + 3]];
        const double sx = cf[0] - cg[0], sy = cf[1] - cg[1];
        out.length[e] = std::sqrt(sx * sx + sy * sy);
        if (u < n) ++count[u + 1];
        if (v < n) ++count[v + 1];
    }
    std::partial_sum(count.begin(), count.end(), count.begin());
    std::vector<std::int32_t> nb(static_cast<size_t>(count[n]));  // per cell: (neighbour, part)
    std::vector<double> part(static_cast<size_t>(count[n]));
    std::vector<std::int64_t> at(count.begin(), count.end() - 1);
    for (std::int64_t e = 0; e < n_edges; ++e) {
        const std::int32_t u = out.u[e], v = out.v[e];
        const double dx = p.x(v) - p.x(u), dy = p.y(v) - p.y(u);
        const double d2 = dx * dx + dy * dy, dist = std::sqrt(d2);
        const double h_u = ((d2 + p.weight(u)) - p.weight(v)) / (2.0 * dist);  // u -> power line
        if (u < n) { nb[at[u]] = v; part[at[u]++] = 0.5 * out.length[e] * h_u; }
        if (v < n) { nb[at[v]] = u; part[at[v]++] = 0.5 * out.length[e] * (dist - h_u); }
    }
    out.areas.assign(static_cast<size_t>(n), 0.0);
    for (std::int64_t i = 0; i < n; ++i) {
        const auto from = count[i], to = count[i + 1];
        for (auto k = from + 1; k < to; ++k)  // insertion sort by neighbour: a cell has a few
            for (auto q = k; q > from && p.lower(nb[q], nb[q - 1]); --q) {
                std::swap(nb[q], nb[q - 1]);
                std::swap(part[q], part[q - 1]);
            }
        double sum = 0.0;
        for (auto k = from; k < to; ++k) sum += part[k];
        out.areas[i] = sum;
    }
    // corners: (face, corner) for every primary corner, grouped by corner, in face order
    std::fill(count.begin(), count.end(), 0);
    for (std::int64_t k = 0; k < 3 * n_faces; ++k)
        if (faces[k] < n) ++count[faces[k] + 1];
    std::partial_sum(count.begin(), count.end(), count.begin());
    out.corners.resize(static_cast<size_t>(2 * count[n]));
    at.assign(count.begin(), count.end() - 1);
    for (std::int64_t k = 0; k < 3 * n_faces; ++k) {
        const auto c = faces[k];
        if (c >= n) continue;
        const auto row = at[c]++;
        out.corners[2 * row] = static_cast<std::int32_t>(k / 3);
        out.corners[2 * row + 1] = static_cast<std::int32_t>(c);
    }
    return true;
}

void check_points(const Doubles& xy, const Doubles& weights) {
    if (xy.ndim() != 2 || xy.shape(1) != 2) throw std::invalid_argument("xy must have shape (n, 2)");
    if (weights.ndim() != 1 || weights.shape(0) != xy.shape(0))
        throw std::invalid_argument("weights must have shape (n,) matching xy");
}

// The faces and edges around the first `n_primary` points (the originals; the rest are images).
// Returns (faces, edges):
//   faces (F, 3) int64: the finite faces with at least one primary corner, counter-clockwise,
//     as input indices;
//   edges (E, 4) int64: every edge with at least one primary endpoint, once, as
//     (u, v, f, g) where f and g index `faces` for the faces on either side, -1 for an
//     infinite face (the edge is on the convex hull).
// Hidden points (empty power cells) appear in neither. If the points do not span two
// dimensions, both arrays have zero rows.
py::tuple regular_triangulation(Doubles xy, Doubles weights, std::int64_t n_primary) {
    check_points(xy, weights);
    std::vector<std::int64_t> faces, edges;
    {
        py::gil_scoped_release release;
        RT rt;
        triangulate(rt, xy.data(), weights.data(), nullptr, xy.shape(0));
        faces_and_edges(rt, n_primary, faces, edges);
    }
    const auto n_faces = static_cast<py::ssize_t>(faces.size() / 3), n_edges = static_cast<py::ssize_t>(edges.size() / 4);
    return py::make_tuple(to_array(std::move(faces), {n_faces, 3}), to_array(std::move(edges), {n_edges, 4}));
}

// One strip of granopack.tessellation.laguerre: the triangulation of the points `local`
// (rows of xy, w; the first n_primary are the strip's own disks), its cells (cells_of), and
// the neighbour pairs of its edges as granopack.tessellation._strip_pairs keeps them.
py::object strip_cells(Doubles xy, Doubles weights, Int64s source, Bools mirrored, Int64s local,
                       std::int64_t n_primary, py::tuple lo, py::tuple hi, double r_max, double min_length) {
    check_points(xy, weights);
    const double low[2] = {lo[0].cast<double>(), lo[1].cast<double>()};
    const double high[2] = {hi[0].cast<double>(), hi[1].cast<double>()};
    const auto m = local.shape(0);
    const std::int64_t* rows = local.data();
    const std::int64_t* src = source.data();
    const bool* mir = mirrored.data();
    Cells c;
    std::vector<std::int32_t> pair_i, pair_j;
    std::vector<double> pair_length;
    bool ok;
    {
        py::gil_scoped_release release;
        std::vector<std::int32_t> faces, edges;
        std::vector<std::int64_t> old_of(static_cast<size_t>(m), -1);  // new number -> row of `local`
        std::int64_t n_numbered = n_primary;
        {
            RT rt;
            triangulate(rt, xy.data(), weights.data(), rows, m);
            // Renumber the vertices in the triangulation's own order (spatially sorted), the
            // strip's disks first, so that everything after reads the points with locality.
            std::int64_t next_primary = 0;
            std::vector<char> visible(static_cast<size_t>(n_primary), 0);
            for (auto v = rt.finite_vertices_begin(); v != rt.finite_vertices_end(); ++v) {
                const std::int64_t k = v->info();
                const auto id = k < n_primary ? next_primary++ : n_numbered++;
                if (k < n_primary) visible[k] = 1;
                old_of[id] = k;
                v->info() = static_cast<std::int32_t>(id);
            }
            for (std::int64_t k = 0; k < n_primary; ++k)  // hidden disks (empty cells): in no face
                if (!visible[k]) old_of[next_primary++] = k;
            faces_and_edges(rt, n_primary, faces, edges);
        }
#if defined(__GLIBC__)
        // give a large triangulation's memory back: glibc keeps freed small blocks otherwise; a
        // small one's (a few MB) is reused by the next call, which would page-fault it in again
        if (m >= TRIM_FROM) malloc_trim(0);
#endif
        // the points in the new numbering: coordinates, weights, original index, mirrored or not
        std::vector<double> lxy(static_cast<size_t>(2 * n_numbered)), lw(static_cast<size_t>(n_numbered));
        std::vector<std::int32_t> lsrc(static_cast<size_t>(n_numbered));
        std::vector<char> lmir(static_cast<size_t>(n_numbered));
        for (std::int64_t id = 0; id < n_numbered; ++id) {
            const auto r = rows[old_of[id]];
            lxy[2 * id] = xy.data()[2 * r];
            lxy[2 * id + 1] = xy.data()[2 * r + 1];
            lw[id] = weights.data()[r];
            lsrc[id] = static_cast<std::int32_t>(src[r]);
            lmir[id] = mir[r];
        }
        const Points p{lxy.data(), lw.data(), nullptr};
        ok = cells_of<std::int32_t>(p, faces.data(), static_cast<std::int64_t>(faces.size() / 3), edges.data(),
                                    static_cast<std::int64_t>(edges.size() / 4), n_primary, low, high, r_max, c);
        if (ok) {
            pair_i.reserve(c.u.size());
            pair_j.reserve(c.u.size());
            pair_length.reserve(c.u.size());
            for (size_t e = 0; e < c.u.size(); ++e) {
                if (!(c.length[e] > min_length) || lmir[c.u[e]] || lmir[c.v[e]]) continue;
                const auto i = lsrc[c.u[e]], j = lsrc[c.v[e]];
                const bool i_primary = c.u[e] < n_primary, j_primary = c.v[e] < n_primary;
                const auto own_end = i_primary ? i : j, far_end = i_primary ? j : i;
                if (i == j || !((i_primary && j_primary) || own_end < far_end)) continue;
                pair_i.push_back(std::min(i, j));
                pair_j.push_back(std::max(i, j));
                pair_length.push_back(c.length[e]);
            }
            for (size_t k = 1; k < c.corners.size(); k += 2)
                c.corners[k] = lsrc[c.corners[k]];
            std::vector<double> areas(static_cast<size_t>(n_primary));  // back in the strip's order
            for (std::int64_t id = 0; id < n_primary; ++id) areas[old_of[id]] = c.areas[id];
            c.areas.swap(areas);
            std::vector<std::int32_t>().swap(c.u);  // not returned: freed before the arrays are made
            std::vector<std::int32_t>().swap(c.v);
            std::vector<double>().swap(c.length);
        }
    }
    if (!ok) return py::none();
    const auto n_pairs = static_cast<py::ssize_t>(pair_i.size());
    const auto n_faces = static_cast<py::ssize_t>(c.centres.size() / 2);
    const auto n_corners = static_cast<py::ssize_t>(c.corners.size() / 2);
    return py::make_tuple(to_array(std::move(c.areas), {static_cast<py::ssize_t>(n_primary)}),
                          py::make_tuple(to_array(std::move(pair_i), {n_pairs}), to_array(std::move(pair_j), {n_pairs}),
                                         to_array(std::move(pair_length), {n_pairs})),
                          to_array(std::move(c.centres), {n_faces, 2}), to_array(std::move(c.corners), {n_corners, 2}));
}

// Runs work(t) for t in [0, threads) on that many threads (the caller's being one of them).
template <class F>
void in_threads(int threads, F work) {
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
    work(0);
    for (auto& thread : pool) thread.join();
}

// granopack.tessellation._sorted_pairs: the (i, j, length) pairs of every strip (a list of
// tuples of arrays, i < j < n), sorted, each pair once, with the lengths of a repeated pair
// summed in the order they come. Sorted in place in the result's own arrays (a counting sort by
// i, then by j within each i's few rows), so no copy of the input is made; `threads` threads
// each sort the pairs of one range of i (each pair's place and sum depend on the pairs only, so
// the result is the same for any number of threads).
py::tuple sorted_pairs(py::list parts, std::int64_t n, int threads) {
    std::vector<Int32s> is, js;
    std::vector<Doubles> ls;
    py::ssize_t m = 0;
    for (const auto& item : parts) {
        const auto part = item.cast<py::tuple>();
        is.push_back(part[0].cast<Int32s>());
        js.push_back(part[1].cast<Int32s>());
        ls.push_back(part[2].cast<Doubles>());
        if (js.back().shape(0) != is.back().shape(0) || ls.back().shape(0) != is.back().shape(0))
            throw std::invalid_argument("i, j and length must have the same length");
        m += is.back().shape(0);
    }
    threads = static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>({threads, 64, n})));
    py::array_t<std::int64_t> pairs({m, py::ssize_t(2)});
    py::array_t<double> total({m});
    std::int64_t kept = 0;
    {
        py::gil_scoped_release release;
        std::int64_t* out = pairs.mutable_data();
        double* sum = total.mutable_data();
        std::vector<std::int64_t> start(static_cast<size_t>(n) + 1, 0), first(static_cast<size_t>(threads) + 1);
        for (int t = 0; t <= threads; ++t) first[t] = n * t / threads;  // thread t: i in [first[t], first[t + 1])
        in_threads(threads, [&](int t) {
            for (const auto& i : is)
                for (py::ssize_t k = 0; k < i.shape(0); ++k)
                    if (i.data()[k] >= first[t] && i.data()[k] < first[t + 1]) ++start[i.data()[k] + 1];
        });
        std::partial_sum(start.begin(), start.end(), start.begin());
        std::vector<std::int64_t> end(static_cast<size_t>(threads));  // rows kept by thread t end here
        std::vector<std::int64_t> at(start.begin(), start.end() - 1);  // the next row of each i
        in_threads(threads, [&](int t) {  // (no allocation in the threads: glibc would keep their arenas)
            const auto lo = first[t], hi = first[t + 1];
            for (size_t p = 0; p < is.size(); ++p)  // stable by i: rows (i, j), lengths
                for (py::ssize_t k = 0; k < is[p].shape(0); ++k) {
                    const auto i = is[p].data()[k];
                    if (i < lo || i >= hi) continue;
                    const auto row = at[i]++;
                    out[2 * row] = i;
                    out[2 * row + 1] = js[p].data()[k];
                    sum[row] = ls[p].data()[k];
                }
            auto next = start[lo];
            for (std::int64_t a = lo; a < hi; ++a) {
                const auto from = start[a], to = start[a + 1];
                for (auto k = from + 1; k < to; ++k)  // stable insertion sort by j: a cell has a few neighbours
                    for (auto q = k; q > from && out[2 * q + 1] < out[2 * (q - 1) + 1]; --q) {
                        std::swap(out[2 * q + 1], out[2 * (q - 1) + 1]);
                        std::swap(sum[q], sum[q - 1]);
                    }
                for (auto k = from; k < to; ++k) {  // compact in place, repeats summed
                    if (k != from && out[2 * k + 1] == out[2 * (next - 1) + 1]) {
                        sum[next - 1] += sum[k];
                    } else {
                        out[2 * next] = a;
                        out[2 * next + 1] = out[2 * k + 1];
                        sum[next++] = sum[k];
                    }
                }
            }
            end[t] = next;
        });
        for (int t = 0; t < threads; ++t) {  // close the holes between the threads' runs
            const auto from = start[first[t]], count = end[t] - from;
            std::memmove(out + 2 * kept, out + 2 * from, static_cast<size_t>(2 * count) * sizeof(std::int64_t));
            std::memmove(sum + kept, sum + from, static_cast<size_t>(count) * sizeof(double));
            kept += count;
        }
    }
    return py::make_tuple(pairs[py::slice(0, kept, 1)], total[py::slice(0, kept, 1)]);
}

// granopack.tessellation._gaps of an orthogonal box, in `threads` threads: for each pair (i, j),
// the minimum-image centre distance minus both radii, with the same operations as
// Box.minimum_image (d -= L rint(d / L), as np.round, on the axes of period L > 0) and
// sqrt(dx^2 + dy^2).
py::array_t<double> gaps(Doubles positions, Doubles radii, Int64s pairs, py::tuple periods, int threads) {
    check_points(positions, radii);
    if (pairs.ndim() != 2 || pairs.shape(1) != 2) throw std::invalid_argument("pairs must have shape (m, 2)");
    const double period[2] = {periods[0].cast<double>(), periods[1].cast<double>()};
    const auto m = pairs.shape(0);
    py::array_t<double> out({m});
    {
        py::gil_scoped_release release;
        const double* xy = positions.data();
        const double* r = radii.data();
        const std::int64_t* ij = pairs.data();
        double* gap = out.mutable_data();
        threads = static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>({threads, 64, m / 65536 + 1})));
        in_threads(threads, [&](int t) {
            for (py::ssize_t k = m * t / threads; k < m * (t + 1) / threads; ++k) {
                const auto a = ij[2 * k], b = ij[2 * k + 1];
                double d[2] = {xy[2 * b] - xy[2 * a], xy[2 * b + 1] - xy[2 * a + 1]};
                for (int axis = 0; axis < 2; ++axis)
                    if (period[axis] > 0) d[axis] -= period[axis] * std::rint(d[axis] / period[axis]);
                gap[k] = (std::sqrt(d[0] * d[0] + d[1] * d[1]) - r[a]) - r[b];
            }
        });
    }
    return out;
}

}  // namespace

PYBIND11_MODULE(_regular, m) {
    m.doc() = "Regular (weighted Delaunay) triangulation of weighted 2D points through CGAL, and the Laguerre "
              "cells of a strip computed from it";
    m.def("regular_triangulation", &regular_triangulation, py::arg("xy"), py::arg("weights"), py::arg("n_primary"),
          "Regular triangulation of points xy (n, 2) with weights (n,), restricted to the "
          "first n_primary points: (faces (F, 3), edges (E, 4) as u, v, face, face; -1 = infinite).");
    m.def("strip_cells", &strip_cells, py::arg("xy"), py::arg("weights"), py::arg("source"), py::arg("mirrored"),
          py::arg("local"), py::arg("n_primary"), py::arg("lo"), py::arg("hi"), py::arg("r_max"),
          py::arg("min_length"),
          "One strip of granopack.tessellation.laguerre: (areas, (i, j, length), centres, corners) or None.");
    m.def("sorted_pairs", &sorted_pairs, py::arg("parts"), py::arg("n"), py::arg("threads") = 1,
          "granopack.tessellation._sorted_pairs: sorted unique pairs (M, 2) int64 and summed lengths (M,) "
          "of a list of (i, j, length).");
    m.def("gaps", &gaps, py::arg("positions"), py::arg("radii"), py::arg("pairs"), py::arg("periods"),
          py::arg("threads") = 1,
          "granopack.tessellation._gaps of an orthogonal box (periods: the period of each axis, 0 if bounded): "
          "(M,) minimum-image centre distance minus both radii of each pair.");
}
