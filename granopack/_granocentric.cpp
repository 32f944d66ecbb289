// The granocentric sampler's arithmetic per neighbour, fused into one pass (granopack.granocentric).
//
// `round_` and `parts` do, element by element and in the same order, exactly the float64
// operations of the NumPy path (`_round_numpy`, `_parts_numpy` in granocentric.py), so their
// results are bit for bit the same: the same IEEE operations (no fused multiply-adds, see the
// pragmas), sums along a column in the same order, and the same arcsine and tangent: not the
// platform's libm, whose bits differ between libraries and CPU variants, but `trig::asin01` and
// `trig::tan_quadrant` below, fdlibm's algorithms written without branches, of which
// granopack/_trig.py is the NumPy twin, operation for operation. What the kernel saves is the
// passes over memory (one instead of about fifteen) and, as its loops vectorise, most of the
// cost of the two functions.
//
// Arrays are (B, rows), C order: neighbour i of sample j at i * rows + j.
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
// No fused multiply-adds. setup.py compiles this file with -O3 and -fno-trapping-math (the
// loops over a row vectorise, both paths of a selection computed) and -fno-math-errno (sqrt
// becomes the instruction: its arguments are >= 0 or NaN); none of them changes a result.
#pragma GCC optimize("fp-contract=off")
#endif

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <vector>

namespace py = pybind11;

// The loops over a row are compiled twice on x86-64, for AVX2 (4 doubles an instruction; chosen
// at load time on the CPUs that have it) and for the baseline SSE2: the same IEEE operations, so
// the same bits (no FMA: neither target enables it, and contraction is off).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define VECTOR_CLONES
#endif

namespace {

// fdlibm's asin (e_asin.c) and tan (k_tan.c) on the model's domains, without branches: every
// path is computed and the one fdlibm would take selected, so that a loop over them vectorises
// (NaN and infinities in paths not taken are harmless). Coefficients and constants are
// fdlibm's (Sun Microsystems, 1993: "Permission to use, copy, modify, and distribute this
// software is freely granted, provided that this notice is preserved"), as hexadecimal literals.
// Error: below 1 ulp as fdlibm documents; measured against 50-digit references in
// docs/model.md (Speed). granopack/_trig.py evaluates the same operations in NumPy.
namespace trig {

inline double low_cleared(double v) {  // fdlibm's SET_LOW_WORD(v, 0)
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    b &= 0xFFFFFFFF00000000ULL;
    std::memcpy(&v, &b, sizeof b);
    return v;
}

constexpr double pio2_hi = 0x1.921fb54442d18p+0, pio2_lo = 0x1.1a62633145c07p-54;
constexpr double pio4_hi = 0x1.921fb54442d18p-1, pio4_lo = 0x1.1a62633145c07p-55;
constexpr double pS0 = 0x1.5555555555555p-3, pS1 = -0x1.4d61203eb6f7dp-2, pS2 = 0x1.9c1550e884455p-3,
                 pS3 = -0x1.48228b5688f3bp-5, pS4 = 0x1.9efe07501b288p-11, pS5 = 0x1.23de10dfdf709p-15;
constexpr double qS1 = -0x1.33a271c8a2d4bp+1, qS2 = 0x1.02ae59c598ac8p+1, qS3 = -0x1.6066c1b8d0159p-1,
                 qS4 = 0x1.3b8c5b12e9282p-4;
constexpr double ASIN_NEAR = 0x1.f3333p-1;  // fdlibm's 0x3fef3333: |x| > 0.975
// tan: k_tan.c's T[0..12]; the reduction y - π/2 = y - pio2_1 - pio2_2 - pio2_2t (e_rem_pio2.c's parts)
constexpr double T0 = 0x1.5555555555563p-2, T1 = 0x1.111111110fe7ap-3, T2 = 0x1.ba1ba1bb341fep-5,
                 T3 = 0x1.664f48406d637p-6, T4 = 0x1.226e3e96e8493p-7, T5 = 0x1.d6d22c9560328p-9,
                 T6 = 0x1.7dbc8fee08315p-10, T7 = 0x1.344d8f2f26501p-11, T8 = 0x1.026f71a8d1068p-12,
                 T9 = 0x1.47e88a03792a6p-14, T10 = 0x1.2b80f32f0a7e9p-14, T11 = -0x1.375cbdb605373p-16,
                 T12 = 0x1.b2a7074bf7ad4p-16;
constexpr double pio2_1 = 0x1.921fb544p+0, pio2_2 = 0x1.0b4611a6p-34, pio2_2t = 0x1.3198a2e037073p-69;
constexpr double TAN_BIG = 0x1.59428p-1;     // fdlibm's 0x3FE59428: |x| >= 0.6744
constexpr double TAN_REDUCE = 0x1.921fcp-1;  // s_tan.c's 0x3fe921fb: |x| > π/4 is reduced

// asin(x) for 0 <= x <= 1 (or NaN).
inline double asin01(double x) {
    const bool small = x < 0.5;
    const double t = small ? x * x : (1.0 - x) * 0.5;
    const double p = t * (pS0 + t * (pS1 + t * (pS2 + t * (pS3 + t * (pS4 + t * pS5)))));
    const double q = 1.0 + t * (qS1 + t * (qS2 + t * (qS3 + t * qS4)));
    const double r = p / q;
    const double s = std::sqrt(t);
    const double near = pio2_hi - (2.0 * (s + s * r) - pio2_lo);
    const double w = low_cleared(s);  // w + c = sqrt(t)
    const double c = (t - w * w) / (s + w);
    const double mid = pio4_hi - ((2.0 * s * r - (pio2_lo - 2.0 * c)) - (pio4_hi - 2.0 * w));
    const double below = x + x * r;
    return small ? below : (x >= ASIN_NEAR ? near : mid);
}

// tan(y) for 0 <= y <= fl(π/2) (or NaN): fdlibm's kernel on y, or on y - π/2 (a double-double,
// accurate to ~2^-120 absolute) for y > π/4, as -1/tan.
inline double tan_quadrant(double y) {
    const bool red = y >= TAN_REDUCE;
    const double r1 = y - pio2_1;  // exact (Sterbenz) where it is used
    const double t = r1 - pio2_2;  // two-sum of r1 and -pio2_2, then - pio2_2t
    const double bv = t - r1;
    const double e = ((r1 - (t - bv)) + (-pio2_2 - bv)) - pio2_2t;
    const double h = t + e;  // fast two-sum: |t| >= 6e-17 > |e|
    const double l = (t - h) + e;
    const double x0 = red ? h : y;
    const double y0 = red ? l : 0.0;
    const double one = red ? -1.0 : 1.0;  // fdlibm's iy, and the sign of x0
    const bool big = std::fabs(x0) >= TAN_BIG;
    const double xb = (pio4_hi - x0 * one) + (pio4_lo - y0 * one);
    const double x = big ? xb : x0;
    const double yt = big ? 0.0 : y0;
    const double z = x * x;
    const double w = z * z;
    double r = T1 + w * (T3 + w * (T5 + w * (T7 + w * (T9 + w * T11))));
    const double v = z * (T2 + w * (T4 + w * (T6 + w * (T8 + w * (T10 + w * T12)))));
    const double s = z * x;
    r = yt + z * (s * (r + v) + yt);
    r += T0 * s;
    const double ww = x + r;
    // one division for fdlibm's two: w²/(w + iy) where big, -1/w (reduced, not big) otherwise
    const double q = (big ? ww * ww : -1.0) / (big ? ww + one : ww);
    const double bigv = one * (one - 2.0 * (x - (q - r)));
    const double zc = low_cleared(ww);  // -1/(x + r), accurately
    const double vv = r - (zc - x);
    const double tc = low_cleared(q);
    const double sc = 1.0 + tc * zc;
    const double odd = tc + q * (sc + tc * vv);
    return big ? bigv : (red ? odd : ww);
}

}  // namespace trig

using Array = py::array_t<double, py::array::c_style>;
using Counts = py::array_t<std::int64_t, py::array::c_style>;

void check(const py::array& a, py::ssize_t b, py::ssize_t rows, const char* name) {
    if (a.ndim() != 2 || a.shape(0) != b || a.shape(1) != rows)
        throw std::invalid_argument(std::string(name) + ": expected a (B, rows) array");
}

void check1(const py::array& a, py::ssize_t rows, const char* name) {
    if (a.ndim() != 1 || a.shape(0) != rows) throw std::invalid_argument(std::string(name) + ": expected (rows,)");
}

// a_j, a_j**dim and u_j of neighbour (rj, s) around rc, as _half/_radical, GEOMETRIES' power and angle.
inline double boundary(bool half, double s, double rc, double rj) {
    if (half) {
        double a = s * 0.5;
        return a + rc;
    }
    double d = rj + rc;
    d += s;
    double a = d * d;
    a += rc * rc;
    a -= rj * rj;
    return a / (d * 2.0);
}

inline double angle(int dim, double rj, double d) {
    double x = rj / d;
    if (dim == 2) return trig::asin01(x);
    x *= x;
    double c = 1.0 - x;
    c = std::sqrt(c);
    c += 1.0;
    return x / c;
}

// A row's angles u and powers a**dim of its neighbours (radii rj, gaps s) around centres rc.
template <bool HALF, int DIM>
VECTOR_CLONES void angles(const double* __restrict rj, const double* __restrict s, const double* __restrict rc,
            double* __restrict power, double* __restrict theta, py::ssize_t rows) {
    for (py::ssize_t j = 0; j < rows; ++j) {
        const double a = boundary(HALF, s[j], rc[j], rj[j]);
        double p = a * a;
        if (DIM == 3) p *= a;
        power[j] = p;
        double d = rj[j] + rc[j];
        d += s[j];
        theta[j] = angle(DIM, rj[j], d);
    }
}

// A row's angles and powers looked up in a table (indices clipped to [0, last]).
void lookup(const std::int64_t* __restrict code, const double* __restrict theta_table,
            const double* __restrict power_table, py::ssize_t last, double* __restrict theta,
            double* __restrict power, py::ssize_t rows) {
    for (py::ssize_t j = 0; j < rows; ++j) {
        const std::int64_t c = code[j] < 0 ? 0 : (code[j] > last ? last : code[j]);
        theta[j] = theta_table[c];
        power[j] = power_table[c];
    }
}

// A row's acceptance: each column's neighbour is kept while the column is alive and its running
// sum stays <= limit; a rejected one's angle is zeroed, and so are those of a dead column.
VECTOR_CLONES void accept(double* __restrict th, double* __restrict sum, double* __restrict live, double* __restrict count,
            py::ssize_t rows, double limit) {
    for (py::ssize_t j = 0; j < rows; ++j) {
        const double u = th[j];
        const double s0 = sum[j];
        const double next = s0 + u;
        const bool ok = (live[j] != 0.0) & (next <= limit);
        sum[j] = ok ? next : s0;
        count[j] = count[j] + (ok ? 1.0 : 0.0);
        th[j] = ok ? u : 0.0;
        live[j] = ok ? 1.0 : 0.0;
    }
}

// One round: fill theta and power (computed from rj, s, rc; or looked up, `code` into the
// tables; or, with neither, given), accept neighbours while the running sum from `tot` stays <= limit, zero the angles
// of the rest; write each column's count of accepted neighbours into k and its sum into new_tot.
// Row by row: first every angle of the row (one loop without branches, which vectorises; the
// angles after a column's rejected one are computed and then zeroed, as in the NumPy path),
// then the acceptance.
void round_(Array theta, Array power, Array tot, double limit, Counts k, Array new_tot, std::optional<Array> rj,
            std::optional<Array> s, std::optional<Array> rc, bool half, int dim, std::optional<Counts> code,
            std::optional<Array> table_theta, std::optional<Array> table_power) {
    const py::ssize_t b = theta.shape(0), rows = theta.ndim() == 2 ? theta.shape(1) : -1;
    check(theta, b, rows, "theta");
    check(power, b, rows, "power");
    check1(tot, rows, "tot");
    check1(k, rows, "k");
    check1(new_tot, rows, "new_tot");
    const bool compute = rj.has_value();
    const bool table = code.has_value();
    if (table) {
        if (compute || !table_theta || !table_power || table_theta->size() != table_power->size() ||
            table_theta->size() == 0)
            throw std::invalid_argument("code goes with table_theta and table_power of one size, without rj");
        check(*code, b, rows, "code");
    }
    if (compute) {
        if (!s || !rc) throw std::invalid_argument("rj, s and rc go together");
        check(*rj, b, rows, "rj");
        check(*s, b, rows, "s");
        check1(*rc, rows, "rc");
    }
    double* th = theta.mutable_data();
    double* pw = power.mutable_data();
    const double* t0 = tot.data();
    std::int64_t* kk = k.mutable_data();
    double* sum = new_tot.mutable_data();
    const double* r = compute ? rj->data() : nullptr;
    const double* g = compute ? s->data() : nullptr;
    const double* c = compute ? rc->data() : nullptr;
    // per column: alive (1.0, 0.0 from its first rejected neighbour on) and accepted, as doubles
    // so that the acceptance vectorises (counts are exact in a double)
    std::vector<double> state(2 * static_cast<std::size_t>(rows));
    double* live = state.data();
    double* count = live + rows;
    for (py::ssize_t j = 0; j < rows; ++j) {
        sum[j] = t0[j];
        live[j] = 1.0;
        count[j] = 0.0;
    }
    for (py::ssize_t i = 0; i < b; ++i) {
        const py::ssize_t row = i * rows;
        double* thr = th + row;
        if (table) {  // as numpy's take(..., mode="clip")
            lookup(code->data() + row, table_theta->data(), table_power->data(), table_theta->size() - 1, thr,
                   pw + row, rows);
        }
        if (compute) {
            const double* rr = r + row;
            const double* gr = g + row;
            double* pwr = pw + row;
            if (dim == 2) {
                if (half) angles<true, 2>(rr, gr, c, pwr, thr, rows);
                else angles<false, 2>(rr, gr, c, pwr, thr, rows);
            } else {
                if (half) angles<true, 3>(rr, gr, c, pwr, thr, rows);
                else angles<false, 3>(rr, gr, c, pwr, thr, rows);
            }
        }
        accept(thr, sum, live, count, rows, limit);
    }
    for (py::ssize_t j = 0; j < rows; ++j) kk[j] = static_cast<std::int64_t>(count[j]);
}

// A row's triangles a² tan(factor · θ) added to the cells (written, if `first`); a rejected
// neighbour (θ = +0) adds tan(+0) · a² = +0.
VECTOR_CLONES void triangles(const double* __restrict theta, const double* __restrict factor,
                             const double* __restrict power, double* __restrict cell, py::ssize_t rows, bool first) {
    if (first) {
        for (py::ssize_t j = 0; j < rows; ++j) cell[j] = trig::tan_quadrant(theta[j] * factor[j]) * power[j];
    } else {
        for (py::ssize_t j = 0; j < rows; ++j) cell[j] += trig::tan_quadrant(theta[j] * factor[j]) * power[j];
    }
}

// Σ_i of each neighbour's part of the cell with the angles factor[j] · theta (2D: a² tan; 3D:
// the cone, Σ a³/c² − Σ a³ times π/3), and the widest factor · theta if `widest`.
py::tuple parts(Array theta, Array power, Array factor, int dim, bool widest) {
    const py::ssize_t b = theta.shape(0), rows = theta.ndim() == 2 ? theta.shape(1) : -1;
    check(theta, b, rows, "theta");
    check(power, b, rows, "power");
    check1(factor, rows, "factor");
    const double* th = theta.data();
    const double* pw = power.data();
    const double* __restrict f = factor.data();
    Array out(rows);
    double* __restrict cell = out.mutable_data();
    std::vector<double> cubes(dim == 3 ? static_cast<std::size_t>(rows) : 0);
    double wide = -INFINITY;
    if (widest) {  // as numpy's max: a NaN stays
        for (py::ssize_t at = 0; at < b * rows; ++at) {
            const double u = th[at] * f[at % rows];
            if (!std::isnan(wide) && !(u <= wide)) wide = u;
        }
    }
    for (py::ssize_t i = 0; i < b; ++i) {
        const double* __restrict thr = th + i * rows;
        const double* __restrict pwr = pw + i * rows;
        if (dim == 2) {
            triangles(thr, f, pwr, cell, rows, i == 0);
        } else {
            for (py::ssize_t j = 0; j < rows; ++j) {
                double cc = 1.0 - thr[j] * f[j];
                cc *= cc;
                const double part = pwr[j] / cc;
                cell[j] = i == 0 ? part : cell[j] + part;
                cubes[j] = i == 0 ? pwr[j] : cubes[j] + pwr[j];
            }
        }
    }
    if (dim == 3) {
        for (py::ssize_t j = 0; j < rows; ++j) {
            cell[j] -= cubes[j];
            cell[j] *= M_PI / 3.0;
        }
    }
    return py::make_tuple(out, widest ? wide : 0.0);
}

// One of the two functions on an array, elementwise (for the tests: the twins of granopack/_trig.py).
template <double (*F)(double)>
Array elementwise(Array x) {
    Array out(x.size());
    const double* in = x.data();
    double* o = out.mutable_data();
    for (py::ssize_t j = 0; j < x.size(); ++j) o[j] = F(in[j]);
    return out;
}

}  // namespace

PYBIND11_MODULE(_granocentric, m) {
    m.doc() = "The granocentric sampler's arithmetic per neighbour in one pass (bitwise the NumPy path's)";
    // the arrays written to are never converted: a copy would take the results away
    m.def("round_", &round_, py::arg("theta").noconvert(), py::arg("power").noconvert(), py::arg("tot"),
          py::arg("limit"), py::arg("k").noconvert(), py::arg("new_tot").noconvert(), py::arg("rj") = py::none(), py::arg("s") = py::none(), py::arg("rc") = py::none(),
          py::arg("half") = true, py::arg("dim") = 2, py::arg("code") = py::none(), py::arg("table_theta") = py::none(),
          py::arg("table_power") = py::none());
    m.def("parts", &parts, py::arg("theta"), py::arg("power"), py::arg("factor"), py::arg("dim"), py::arg("widest"));
    m.def("asin", &elementwise<trig::asin01>, py::arg("x"), "fdlibm's asin of each x in [0, 1] (granopack._trig.asin's twin), (N,)");
    m.def("tan", &elementwise<trig::tan_quadrant>, py::arg("y"), "fdlibm's tan of each y in [0, π/2] (granopack._trig.tan's twin), (N,)");
}
