// The Laguerre (power) cells of weighted 3D points, through CGAL's Regular_triangulation_3.
//
// The dual of a regular triangulation with weights w_i = r_i^2 is the Laguerre diagram of the
// spheres: each finite edge (u, v) is dual to the face shared by cells u and v, a polygon whose
// corners are the power centres (weighted circumcentres) of the tetrahedra around the edge, in
// circulation order. CGAL's Epick kernel evaluates every predicate exactly (filtered interval
// arithmetic with an exact fallback), so cospherical and coplanar input (lattices) needs no
// special case; points whose power cell is empty are hidden and simply are not vertices
// (CGAL::Discard_hidden_points: they are not stored, which makes the insertion ~3x faster).
//
// The triangulation is copied out of CGAL into flat arrays (the vertices, and the tetrahedra with
// an original corner: corners, neighbours and power centre in one 64-byte line each) and CGAL's
// structure freed before the walk: the walk then reads one cache line per tetrahedron instead of
// CGAL's cells and vertices.
//
// Everything per face is done here, in one walk over each original's star of tetrahedra (the
// rings of tetrahedra around the edges would be ~40 million indices at 10^6 spheres): face
// areas, the cell volumes as pyramids over their faces, V_i = sum_j A_ij h_ij / 3 with h_ij the
// signed distance from centre i to the power plane of i and j (valid whether or not the centre
// lies in its cell), and each cell's bounding box (its corners are the power centres of its star).
//
// The results do not depend on how the box was cut into slabs, bit for bit: each power centre is
// computed from its tetrahedron's corners in lexicographic order, each face's area vector with
// the lexicographically smaller of its two spheres as origin, and every sum (area vectors over a
// face's ring, volumes over a cell's faces) is accumulated in 128-bit fixed point, which is
// exact and so independent of the order in which CGAL enumerates a star. The fixed-point grid
// is set by the box alone (`extent`, at least the longest distance from a sphere to a corner of
// its own cell) and is ~2^-100 of it: finer than float64 for any cell.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Regular_triangulation_3.h>
#include <CGAL/Regular_triangulation_cell_base_3.h>
#include <CGAL/Regular_triangulation_vertex_base_3.h>
#include <CGAL/Triangulation_cell_base_with_info_3.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

namespace py = pybind11;

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Vbb = CGAL::Regular_triangulation_vertex_base_3<K>;
using Vb = CGAL::Triangulation_vertex_base_with_info_3<std::int64_t, K, Vbb>;
using Cbb = CGAL::Regular_triangulation_cell_base_3<K, CGAL::Triangulation_cell_base_3<K>, CGAL::Discard_hidden_points>;
using Cb = CGAL::Triangulation_cell_base_with_info_3<std::int64_t, K, Cbb>;
using Tds = CGAL::Triangulation_data_structure_3<Vb, Cb>;
using RT = CGAL::Regular_triangulation_3<K, Tds>;
using WP = K::Weighted_point_3;
using P = K::Point_3;

using Doubles = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Indices = py::array_t<std::int64_t>;

namespace {

using Fixed = __int128;

// The cells of the first n_primary points, or false if one of them may be wrong.
struct Cells {
    std::vector<double> volumes;           // (n_primary,)
    std::vector<double> bounds;            // (n_primary, 6): lowest x y z, highest x y z of each cell
    std::vector<std::int64_t> edge_rows;   // (E, 2) flattened: u, v input indices
    std::vector<double> areas;             // (E,)
    std::vector<std::uint8_t> present;     // (n_primary,) 1 if the point is a vertex
};

// A 128-bit fixed-point grid of step 2^-100 * unit: x / step truncated, refusing what would not fit.
struct Grid {
    double inverse;  // 1 / step, a power of two (the scaling is exact)
    double step;
    Fixed operator()(double x) const {
        const double scaled = x * inverse;
        if (!(std::fabs(scaled) < 0x1p120)) throw std::runtime_error("regular_cells_3: a term beyond the fixed-point grid");
        // in two 64-bit halves (libgcc's double -> __int128 is several times slower): both
        // truncations and the remainder are exact, and together they truncate `scaled`
        const auto high = static_cast<std::int64_t>(scaled * 0x1p-60);
        const double rest = scaled - static_cast<double>(high) * 0x1p60;
        return static_cast<Fixed>(high) * (Fixed(1) << 60) + static_cast<std::int64_t>(rest);
    }
    double value(Fixed f) const { return static_cast<double>(f) * step; }
};

Grid grid_of(double unit) {
    return Grid{std::ldexp(1.0, 100) / unit, unit * std::ldexp(1.0, -100)};
}

// The triangulation around the primaries, copied out of CGAL into flat arrays (so that CGAL's
// structure can be freed before the walk, and the walk reads one cache line per tetrahedron
// instead of CGAL's cells and vertices): the vertices in CGAL's order (its spatial sort) and the
// tetrahedra with a primary corner, each with its corners, its neighbours and its power centre.
struct Vertex {
    double x, y, z, w;  // centre and weight
};
struct alignas(64) Tet {
    std::int32_t corner[4];     // vertex rows (-1: the infinite vertex)
    std::int32_t neighbour[4];  // tet rows, opposite corner k (-1: a tetrahedron without a primary corner)
    double centre[3];           // power centre
};
struct Mesh {
    std::vector<Vertex> vertices;
    std::vector<std::int64_t> input;        // input index of each vertex row
    std::vector<std::uint8_t> primary;      // 1 if the row is a primary (8x smaller than `input`: stays in cache)
    std::vector<Tet> tets;
};

bool lex_less(const Vertex& a, const Vertex& b) {
    if (a.x != b.x) return a.x < b.x;
    if (a.y != b.y) return a.y < b.y;
    return a.z < b.z;
}

// Copies the triangulation around the primaries into `mesh` and checks every power centre: false
// if a primary may have a wrong cell. Each power centre is computed from its tetrahedron's corners
// in lexicographic order, and checked: every point left out of the triangulation lies outside the
// region lo_k <= n_k . x <= hi_k (k = 0, 1, 2; unit normals n_k: the axes for an orthogonal box,
// the face normals of a triclinic one), so its power distance from the centre is at least
// depth^2 - r_max^2 (depth: the centre's distance to the region's nearest face), which must not
// undercut the squared radius of the tetrahedron's orthogonal sphere (else the cell may be wrong).
bool extract(RT& rt, std::int64_t n_primary, const double normals[9], const double lo[3], const double hi[3],
             double r_max, Mesh& mesh) {
    if (rt.dimension() != 3) return false;
    if (rt.number_of_cells() >= static_cast<size_t>(std::numeric_limits<std::int32_t>::max()))
        throw std::runtime_error("regular_cells_3: too many tetrahedra for one call");
    // vertex rows: each vertex's info becomes its row (its input index moves to mesh.input)
    mesh.vertices.reserve(rt.number_of_vertices());
    mesh.input.reserve(rt.number_of_vertices());
    mesh.primary.reserve(rt.number_of_vertices());
    for (auto v = rt.finite_vertices_begin(); v != rt.finite_vertices_end(); ++v) {
        const auto& p = v->point();
        mesh.input.push_back(v->info());
        mesh.primary.push_back(v->info() < n_primary);
        v->info() = static_cast<std::int64_t>(mesh.vertices.size());
        mesh.vertices.push_back({p.x(), p.y(), p.z(), p.weight()});
    }
    rt.infinite_vertex()->info() = -1;
    const auto primary = [&](std::int64_t row) { return row >= 0 && mesh.primary[static_cast<size_t>(row)]; };
    double scale = 0.0;
    for (int k = 0; k < 3; ++k) scale = std::max(scale, hi[k] - lo[k]);
    scale *= scale;
    const auto centre_fn = rt.geom_traits().construct_weighted_circumcenter_3_object();
    std::vector<RT::Cell_handle> handles;
    handles.reserve(rt.number_of_finite_cells());
    mesh.tets.reserve(rt.number_of_finite_cells());
    // reading each cell's corners waits on fetching them (CGAL's vertices, in insertion order): the
    // corners of the cell `prefetch_ahead` cells further on are requested ahead
    constexpr int prefetch_ahead = 8;
    auto ahead = rt.all_cells_begin();
    for (int k = 0; k < prefetch_ahead && ahead != rt.all_cells_end(); ++k) ++ahead;
    for (auto c = rt.all_cells_begin(); c != rt.all_cells_end(); ++c) {
        if (ahead != rt.all_cells_end()) {
            for (int k = 0; k < 4; ++k) __builtin_prefetch(&ahead->vertex(k)->info());
            ++ahead;
        }
        c->info() = -1;
        Tet t;
        bool primary_corner = false;
        for (int k = 0; k < 4; ++k) {
            t.corner[k] = static_cast<std::int32_t>(c->vertex(k)->info());
            primary_corner = primary_corner || primary(t.corner[k]);
        }
        if (!primary_corner) continue;
        if (rt.is_infinite(c)) return false;  // a primary on the hull of the point set
        std::array<const WP*, 4> p = {&c->vertex(0)->point(), &c->vertex(1)->point(), &c->vertex(2)->point(),
                                      &c->vertex(3)->point()};
        auto order = [&p](int i, int j) {
            const auto &a = *p[i], &b = *p[j];
            if (b.x() < a.x() || (b.x() == a.x() && (b.y() < a.y() || (b.y() == a.y() && b.z() < a.z()))))
                std::swap(p[i], p[j]);
        };
        order(0, 1), order(2, 3), order(0, 2), order(1, 3), order(1, 2);  // a sorting network of four
        const P x = centre_fn(*p[0], *p[1], *p[2], *p[3]);
        const double dx = x.x() - p[0]->x(), dy = x.y() - p[0]->y(), dz = x.z() - p[0]->z();
        const double rho2 = std::max(dx * dx + dy * dy + dz * dz - p[0]->weight(), 0.0);
        t.centre[0] = x.x(), t.centre[1] = x.y(), t.centre[2] = x.z();
        double depth = INFINITY;
        for (int k = 0; k < 3; ++k) {
            const double s = normals[3 * k] * t.centre[0] + normals[3 * k + 1] * t.centre[1] + normals[3 * k + 2] * t.centre[2];
            depth = std::min({depth, s - lo[k], hi[k] - s});
        }
        if (!(depth > 0 && depth * depth - r_max * r_max >= rho2 * (1 + 1e-9) + 1e-14 * scale)) return false;
        c->info() = static_cast<std::int64_t>(mesh.tets.size());
        mesh.tets.push_back(t);
        handles.push_back(c);
    }
    for (size_t k = 0; k < handles.size(); ++k) {
        if (k + prefetch_ahead < handles.size())
            for (int i = 0; i < 4; ++i) __builtin_prefetch(&handles[k + prefetch_ahead]->neighbor(i)->info());
        for (int i = 0; i < 4; ++i) mesh.tets[k].neighbour[i] = static_cast<std::int32_t>(handles[k]->neighbor(i)->info());
    }
    return true;
}

// The cells of the primaries from the mesh. Each tetrahedron c around a primary u, for each of
// its three other corners v, is one step c -> c' of the ring around the edge (u, v) (c' = the next
// tetrahedron in CGAL's circulation order, in u's star too), adding (x_c - p_a) x (x_c' - p_a) to
// twice that face's area vector, a the lexicographically smaller of u and v (the same terms,
// negated, as seen from v); each face is summed once, from the primary met first (in vertex order).
void walk(const Mesh& mesh, std::int64_t n_primary, double extent, Cells& out) {
    const auto n_rows = static_cast<std::int32_t>(mesh.vertices.size());
    const auto& V = mesh.vertices;
    const auto& T = mesh.tets;
    const auto& is_primary = mesh.primary;
    for (std::int32_t r = 0; r < n_rows; ++r)
        if (is_primary[static_cast<size_t>(r)]) out.present[static_cast<size_t>(mesh.input[static_cast<size_t>(r)])] = 1;
    // the stars of the primaries (the tetrahedra around each), in one array
    std::vector<std::int32_t> star_start(static_cast<size_t>(n_rows) + 1, 0);
    for (const auto& t : T)
        for (int k = 0; k < 4; ++k)
            if (t.corner[k] >= 0 && is_primary[static_cast<size_t>(t.corner[k])]) ++star_start[static_cast<size_t>(t.corner[k]) + 1];
    for (size_t r = 0; r < static_cast<size_t>(n_rows); ++r) star_start[r + 1] += star_start[r];
    std::vector<std::int32_t> stars(static_cast<size_t>(star_start.back()));
    {
        std::vector<std::int32_t> fill(star_start.begin(), star_start.end() - 1);
        for (size_t c = 0; c < T.size(); ++c)
            for (int k = 0; k < 4; ++k) {
                const std::int32_t r = T[c].corner[k];
                if (r >= 0 && is_primary[static_cast<size_t>(r)]) stars[static_cast<size_t>(fill[static_cast<size_t>(r)]++)] = static_cast<std::int32_t>(c);
            }
    }
    // extent: a power of two >= the longest sphere-to-own-cell-corner distance, which bounds every
    // term below (area terms by extent^2, volume terms by extent^3).
    int exponent;
    std::frexp(extent, &exponent);
    const double unit = std::ldexp(1.0, exponent);
    const Grid area_grid = grid_of(unit * unit), volume_grid = grid_of(unit * unit * unit);
    std::vector<Fixed> volume_sum(static_cast<size_t>(n_primary), 0);
    std::vector<std::int32_t> slot_of(static_cast<size_t>(n_rows), -1);  // v -> row of `faces` for this u
    std::vector<std::array<Fixed, 3>> faces;                             // twice the area vectors of u's faces
    std::vector<std::int32_t> face_vertex;
    constexpr size_t prefetch_ahead = 16;
    for (std::int32_t u = 0; u < n_rows; ++u) {
        if (!is_primary[static_cast<size_t>(u)]) continue;
        faces.clear();
        face_vertex.clear();
        const Vertex& pu = V[static_cast<size_t>(u)];
        const std::int64_t iu_input = mesh.input[static_cast<size_t>(u)];
        double* low = &out.bounds[static_cast<size_t>(iu_input) * 6];
        double* high = low + 3;
        for (int k = 0; k < 3; ++k) low[k] = INFINITY, high[k] = -INFINITY;
        for (auto k = star_start[static_cast<size_t>(u)]; k < star_start[static_cast<size_t>(u) + 1]; ++k) {
            // the walk waits on fetching each star's tetrahedra (scattered over T, in CGAL's
            // allocation order): the next ones in `stars` (this star's, then the next primary's)
            // are requested ahead
            if (static_cast<size_t>(k) + prefetch_ahead < stars.size())
                __builtin_prefetch(&T[static_cast<size_t>(stars[static_cast<size_t>(k) + prefetch_ahead])]);
            const Tet& c = T[static_cast<size_t>(stars[static_cast<size_t>(k)])];
            const double* xc = c.centre;
            for (int a = 0; a < 3; ++a) low[a] = std::min(low[a], xc[a]), high[a] = std::max(high[a], xc[a]);
            const int iu = c.corner[0] == u ? 0 : c.corner[1] == u ? 1 : c.corner[2] == u ? 2 : 3;
            for (int jv = 0; jv < 4; ++jv) {
                if (jv == iu) continue;
                const std::int32_t v = c.corner[jv];
                if (is_primary[static_cast<size_t>(v)] && v < u) continue;  // this face is done from v
                const double* xn = T[static_cast<size_t>(c.neighbour[RT::next_around_edge(iu, jv)])].centre;
                auto& slot = slot_of[static_cast<size_t>(v)];
                if (slot < 0) {
                    slot = static_cast<std::int32_t>(faces.size());
                    faces.push_back({0, 0, 0});
                    face_vertex.push_back(v);
                }
                const Vertex& pv = V[static_cast<size_t>(v)];
                const Vertex& pa = lex_less(pu, pv) ? pu : pv;
                const double px = xc[0] - pa.x, py = xc[1] - pa.y, pz = xc[2] - pa.z;
                const double qx = xn[0] - pa.x, qy = xn[1] - pa.y, qz = xn[2] - pa.z;
                auto& f = faces[static_cast<size_t>(slot)];
                f[0] += area_grid(py * qz - pz * qy);
                f[1] += area_grid(pz * qx - px * qz);
                f[2] += area_grid(px * qy - py * qx);
            }
        }
        for (size_t k = 0; k < faces.size(); ++k) {
            const double fx = area_grid.value(faces[k][0]), fy = area_grid.value(faces[k][1]),
                         fz = area_grid.value(faces[k][2]);
            const std::int32_t v = face_vertex[k];
            slot_of[static_cast<size_t>(v)] = -1;
            const double area = 0.5 * std::sqrt(fx * fx + fy * fy + fz * fz);
            // h: signed distance from the smaller sphere a to the plane, the other's is dist - h
            const Vertex& pv = V[static_cast<size_t>(v)];
            const bool u_first = lex_less(pu, pv);
            const Vertex& pa = u_first ? pu : pv;
            const Vertex& pb = u_first ? pv : pu;
            const double dx = pb.x - pa.x, dy = pb.y - pa.y, dz = pb.z - pa.z;
            const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
            const double h_a = (dist * dist + pa.w - pb.w) / (2.0 * dist);
            const double h_u = u_first ? h_a : dist - h_a, h_v = u_first ? dist - h_a : h_a;
            const std::int64_t iv_input = mesh.input[static_cast<size_t>(v)];
            volume_sum[static_cast<size_t>(iu_input)] += volume_grid(area * h_u / 3.0);
            const bool v_primary = is_primary[static_cast<size_t>(v)];
            if (v_primary) volume_sum[static_cast<size_t>(iv_input)] += volume_grid(area * h_v / 3.0);
            // as input indices: the primary first, the smaller first when both are
            const bool swap = v_primary && iv_input < iu_input;
            out.edge_rows.push_back(swap ? iv_input : iu_input);
            out.edge_rows.push_back(swap ? iu_input : iv_input);
            out.areas.push_back(area);
        }
    }
    for (std::int64_t u = 0; u < n_primary; ++u)
        out.volumes[static_cast<size_t>(u)] = volume_grid.value(volume_sum[static_cast<size_t>(u)]);
}

}  // namespace

// The Laguerre cells of the first `n_primary` points (the originals; the rest are images, all
// inside the region lo_k <= n_k . x <= hi_k, with n_k the rows of `normals`, that every left-out
// point lies outside of). `extent` bounds the distance from any sphere to a corner of its own
// cell (the sum of the box's edge lengths does) and sets the fixed-point grid; it must be the
// same for every slab of a box.
// Returns None if the image margin may be too small, else (volumes, edges, areas, present, bounds):
//   volumes (n_primary,) float64: cell volumes, 0 for hidden points;
//   edges (E, 2) int64: each triangulation edge with a primary endpoint once, as input
//     indices (u primary, u < v when both are);
//   areas (E,) float64: area of the face dual to each edge (~0 for degenerate faces);
//   present (n_primary,) bool: the point is a vertex (its cell is not empty);
//   bounds (n_primary, 6) float64: lowest x, y, z and highest x, y, z of each cell's corners
//     (NaN for hidden points).
static py::object regular_cells_3(Doubles xyz, Doubles weights, std::int64_t n_primary, Doubles normals, Doubles lo,
                                  Doubles hi, double r_max, double extent) {
    if (xyz.ndim() != 2 || xyz.shape(1) != 3) throw std::invalid_argument("xyz must have shape (n, 3)");
    const auto n = xyz.shape(0);
    if (weights.ndim() != 1 || weights.shape(0) != n)
        throw std::invalid_argument("weights must have shape (n,) matching xyz");
    if (n_primary < 0 || n_primary > n) throw std::invalid_argument("n_primary must be in [0, n]");
    if (lo.size() != 3 || hi.size() != 3) throw std::invalid_argument("lo and hi must have 3 values");
    if (normals.ndim() != 2 || normals.shape(0) != 3 || normals.shape(1) != 3)
        throw std::invalid_argument("normals must have shape (3, 3)");
    if (!(extent > 0 && std::isfinite(extent))) throw std::invalid_argument("extent must be a finite number > 0");
    const double* c = xyz.data();
    const double* w = weights.data();
    const double lo3[3] = {lo.data()[0], lo.data()[1], lo.data()[2]};
    const double hi3[3] = {hi.data()[0], hi.data()[1], hi.data()[2]};
    double n9[9];
    std::copy(normals.data(), normals.data() + 9, n9);
    Cells cells;
    bool ok;
    {
        py::gil_scoped_release release;
        Mesh mesh;
        {
            std::vector<std::pair<WP, std::int64_t>> points;
            points.reserve(static_cast<size_t>(n));
            for (py::ssize_t i = 0; i < n; ++i) points.emplace_back(WP(P(c[3 * i], c[3 * i + 1], c[3 * i + 2]), w[i]), i);
            RT rt;
            rt.insert(points.begin(), points.end());
            std::vector<std::pair<WP, std::int64_t>>().swap(points);
            ok = extract(rt, n_primary, n9, lo3, hi3, r_max, mesh);
        }  // CGAL's triangulation is freed here, before the walk
        cells.volumes.assign(static_cast<size_t>(n_primary), 0.0);
        cells.bounds.assign(static_cast<size_t>(n_primary) * 6, std::numeric_limits<double>::quiet_NaN());
        cells.present.assign(static_cast<size_t>(n_primary), 0);
        if (ok) walk(mesh, n_primary, extent, cells);
    }
    if (!ok) return py::none();
    const auto n_edges = static_cast<std::int64_t>(cells.areas.size());
    Doubles volumes(n_primary);
    Indices edges({n_edges, std::int64_t(2)});
    Doubles areas(n_edges);
    py::array_t<bool> present(n_primary);
    Doubles bounds({n_primary, std::int64_t(6)});
    std::copy(cells.volumes.begin(), cells.volumes.end(), volumes.mutable_data());
    std::copy(cells.edge_rows.begin(), cells.edge_rows.end(), edges.mutable_data());
    std::copy(cells.areas.begin(), cells.areas.end(), areas.mutable_data());
    std::copy(cells.present.begin(), cells.present.end(), present.mutable_data());
    std::copy(cells.bounds.begin(), cells.bounds.end(), bounds.mutable_data());
    return py::make_tuple(volumes, edges, areas, present, bounds);
}

PYBIND11_MODULE(_regular3, m) {
    m.doc() = "Laguerre (power) cells of weighted 3D points, from CGAL's regular triangulation";
    m.def("regular_cells_3", &regular_cells_3, py::arg("xyz"), py::arg("weights"), py::arg("n_primary"),
          py::arg("normals"), py::arg("lo"), py::arg("hi"), py::arg("r_max"), py::arg("extent"),
          "Cells of the first n_primary of the points xyz (n, 3) with weights (n,), every left-out "
          "point lying outside the region lo <= normals @ x <= hi (normals (3, 3), unit rows), extent "
          "bounding the distance from a sphere to its cell's corners: None if the margin may be too "
          "small, else (volumes (n_primary,), edges (E, 2), areas (E,), present (n_primary,), "
          "bounds (n_primary, 6)).");
}
