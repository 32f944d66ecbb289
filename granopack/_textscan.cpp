// The number table of a text block, parsed in one pass (granopack.io.lammps' atom lines), and
// the line scans around it (where a block of n lines ends, which of its lines are odd).
//
// `columns(block, rows, n_cols, usecols, int_cols=[], finite=0, threads=1)` reads `rows` lines of
// whitespace-separated fields (space, tab, CR, VT, FF) from the bytes `block` and returns the
// fields `usecols` of every line as float64 (one row of the answer per field), correctly rounded (std::from_chars: the same
// values as Python's float() and numpy.loadtxt), the fields `int_cols` as int64 (integers, or
// integral floats such as '11.000000', below 2**53 in magnitude), and -1. The first `finite`
// of `usecols` must be finite. It answers only when every line has exactly `n_cols` fields and
// every needed field is a plain decimal number (optional '-' or '+', digits, '.', exponent;
// 'inf' and 'nan' too); otherwise its third answer is the first row it could not read, and the
// caller's NumPy path gives the line-exact message. It holds no Python object while parsing,
// so it releases the GIL; with `threads` >= 2 a large table is parsed in two threads (the same
// answer). Digits of a fraction are taken 8 bytes at a time; a decimal of at most 19 digits and an
// exponent within +-22 is converted exactly here (Clinger's fast path, or a 128-bit remainder), any
// other by std::from_chars.
//
// `line_ends(data, start, n)`: where the n-th line after byte `start` ends (the offset after its
// '\n') and how many whole lines there are up to there (fewer than n when `data` ends first).
// `odd_lines(block, short_len)`: the first line of at most `short_len` bytes (its '\n' counted)
// that holds only whitespace, and the first line whose first word starts with 'ITEM:' (-1 each
// when there is none).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <emmintrin.h>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace py = pybind11;

namespace {

// What a byte is to the scanner: 0 a field's, 1 whitespace between fields, 2 the end of a line.
constexpr std::array<std::uint8_t, 256> kinds() {
    std::array<std::uint8_t, 256> t{};
    t[' '] = t['\t'] = t['\r'] = t['\v'] = t['\f'] = 1;
    t['\n'] = 2;
    return t;
}
constexpr std::array<std::uint8_t, 256> KIND = kinds();

inline std::uint8_t kind(const char* p) { return KIND[static_cast<unsigned char>(*p)]; }

//: Integers up to this magnitude are exact in float64 (granopack.io.packing.MAX_EXACT).
constexpr std::int64_t MAX_EXACT = std::int64_t{1} << 53;

// A number field ends where a separator or the end of the data is.
inline bool ends_here(const char* q, const char* end) { return q == end || kind(q) != 0; }

// The sign rule of Python's float(): one optional '+' (from_chars takes '-' only); '+-1' refused.
inline const char* signed_start(const char* p, const char* end) {
    const char* s = p;
    if (*s == '+') ++s;
    if (s == end || *s == '+' || (*s == '-' && s != p)) return nullptr;
    return s;
}

// Exact powers of ten in float64 (10^22 is the largest).
constexpr double POW10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                            1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

using u128 = unsigned __int128;

// The same powers as exact integers (10^22 < 2**74).
constexpr std::array<u128, 23> pow10_ints() {
    std::array<u128, 23> t{};
    t[0] = 1;
    for (std::size_t k = 1; k < t.size(); ++k) t[k] = 10 * t[k - 1];
    return t;
}
constexpr std::array<u128, 23> POW10_INT = pow10_ints();

inline bool digit(const char* q, const char* end) { return q < end && static_cast<unsigned>(*q - '0') < 10; }

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the 8-byte steps read the bytes little-endian");

constexpr std::uint64_t ZEROS = 0x3030303030303030;  // eight '0'

// Whether the 8 bytes of v are all ASCII digits.
inline bool eight_digits(std::uint64_t v) {
    return ((v & 0xF0F0F0F0F0F0F0F0) | (((v + 0x0606060606060606) & 0xF0F0F0F0F0F0F0F0) >> 4)) == 0x3333333333333333;
}

// The number the 8 ASCII digits of v make (its first byte the most significant digit): pairs,
// fours, then the eight, in three multiplications.
inline std::uint64_t eight_value(std::uint64_t v) {
    v -= ZEROS;
    v = v * 10 + (v >> 8);
    constexpr std::uint64_t mask = 0x000000FF000000FF, mul1 = 100 + (std::uint64_t{1000000} << 32),
                            mul2 = 1 + (std::uint64_t{10000} << 32);
    return (((v & mask) * mul1) + (((v >> 16) & mask) * mul2)) >> 32;
}

// The digits from p appended to w (w = 10^k w + the k digits, modulo 2**64), one by one, or with
// `chunks` 8 at a time while 8 digits follow (a fraction's long run: %.17g, repr); n counts them.
// Returns the end of the digits.
template <bool chunks>
inline const char* digits_into(const char* p, const char* end, std::uint64_t& w, int& n) {
    std::uint64_t v;
    while (chunks && end - p >= 8 && digit(p + 1, end) && (std::memcpy(&v, p, 8), eight_digits(v))) {
        w = 100000000 * w + eight_value(v);
        n += 8;
        p += 8;
    }
    while (digit(p, end)) {
        w = 10 * w + static_cast<unsigned>(*p++ - '0');
        ++n;
    }
    return p;
}

// w / 10^k correctly rounded to float64 (ties to even), for 2**53 < w < 2**64 and 1 <= k <= 22:
// a first guess from two roundings (a few units in the last place off at most), checked and moved
// to the float64 nearest the exact quotient in 128-bit integers. With the guess y = m 2^e
// (2**52 <= m < 2**53, the bits `bits`) and a = max(-e, 0), b = max(e, 0):
//     (w / 10^k - y) / 2^e = D / S,  D = w 2^a - m 10^k 2^b,  S = 10^k 2^b,
// exact integers below 2**127 (w 2^a is about m 10^k <= 2**53 10^22), so y is the answer when
// -S <= 2D <= S (the midpoints; below the lowest m of a binade the next float64 down is half as
// far: -S <= 4D), ties to the even m. The quotient is positive and normal (at least
// 2**53 / 10^22). False when it cannot tell.
inline bool divided(std::uint64_t w, int k, double& v) {
    const double guess = static_cast<double>(w) / POW10[k];
    std::uint64_t bits;
    std::memcpy(&bits, &guess, 8);
    constexpr std::uint64_t low = std::uint64_t{1} << 52;
    for (int step = 0; step < 8; ++step) {
        const std::uint64_t m = (bits & (low - 1)) | low;
        const int e = static_cast<int>(bits >> 52) - 1075;
        const int a = e < 0 ? -e : 0, b = e > 0 ? e : 0;
        if (64 - __builtin_clzll(w) + a > 126 || b > 52) return false;
        const u128 s = POW10_INT[k] << b;
        const auto d = static_cast<__int128>((static_cast<u128>(w) << a) - static_cast<u128>(m) * s);
        const __int128 twice = 2 * d, far = static_cast<__int128>(s);
        if (twice > far || (twice == far && (bits & 1))) {
            ++bits;
        } else if (m == low ? 2 * twice < -far || (2 * twice == -far && (bits & 1)) : twice < -far || (twice == -far && (bits & 1))) {
            --bits;
        } else {
            std::memcpy(&v, &bits, 8);
            return true;
        }
    }
    return false;
}

// The usual field (digits, an optional '.' and digits, an optional exponent) when its digits
// make an integer w < 2**64 (at most 19 of them) and its decimal exponent q is within [-22, 22]:
// for w <= 2**53, w and 10^|q| are exact in float64 and one IEEE multiplication or division
// rounds w 10^q correctly (Clinger's fast path); for a larger w and q < 0, `divided`. Returns the
// field's end, or nullptr to leave the field to from_chars.
inline const char* decimal(const char* s, const char* end, bool negative, double& v) {
    std::uint64_t w = 0;
    int n = 0, q = 0;
    const char* p = digits_into<false>(s, end, w, n);
    if (p < end && *p == '.') {
        const char* f = ++p;
        p = digits_into<true>(p, end, w, n);
        q = -static_cast<int>(p - f);
    }
    if (n == 0 || n > 19) return nullptr;  // 19 digits: w < 10^19 < 2**64, no overflow
    if (p < end && (*p == 'e' || *p == 'E')) {
        ++p;
        bool minus = false;
        if (p < end && (*p == '+' || *p == '-')) minus = *p++ == '-';
        if (!digit(p, end)) return nullptr;
        int e = 0;
        while (digit(p, end) && e < 1000) e = 10 * e + (*p++ - '0');
        if (digit(p, end)) return nullptr;
        q += minus ? -e : e;
    }
    if (!ends_here(p, end) || q < -22 || q > 22) return nullptr;
    double x;
    if (w <= (std::uint64_t{1} << 53)) {
        x = static_cast<double>(w);
        x = q < 0 ? x / POW10[-q] : x * POW10[q];
    } else if (q >= 0 || !divided(w, -q, x)) {
        return nullptr;
    }
    v = negative ? -x : x;
    return p;
}

// Parse the float field at p; on success store it in v and return its end, else nullptr.
inline const char* float_field(const char* p, const char* end, double& v) {
    const char* s = signed_start(p, end);
    if (s == nullptr) return nullptr;
    const bool negative = *s == '-';
    if (const char* q = decimal(s + negative, end, negative, v)) return q;
    auto r = std::from_chars(s, end, v);
    if (r.ec != std::errc() || !ends_here(r.ptr, end)) return nullptr;
    if (std::isnan(v) && std::memchr(s, '(', r.ptr - s) != nullptr) return nullptr;  // 'nan(...)': from_chars only
    return r.ptr;
}

// Parse the integer field at p (digits, or an integral float below 2**53); nullptr if it is none.
inline const char* int_field(const char* p, const char* end, std::int64_t& v) {
    const char* s = signed_start(p, end);
    if (s == nullptr) return nullptr;
    auto r = std::from_chars(s, end, v);
    if (r.ec == std::errc() && ends_here(r.ptr, end)) return (v < MAX_EXACT && v > -MAX_EXACT) ? r.ptr : nullptr;
    double d;
    const char* q = float_field(p, end, d);
    if (q == nullptr || !(std::fabs(d) < static_cast<double>(MAX_EXACT)) || d != std::nearbyint(d)) return nullptr;
    v = static_cast<std::int64_t>(d);
    return q;
}

// What a column is to the parser: skipped, or the float or integer output at `index`.
struct Slot {
    enum Kind : std::uint8_t { skip, real, integer } what = skip;
    std::int32_t index = 0;
};

struct Out {
    double* reals;  // (n_reals, rows), one column after the other
    std::size_t finite;  // the first `finite` reals must be finite
    std::int64_t* ints;  // (n_ints, rows)
};

// Parse the rows from p into rows first, first + 1, ... of out, whose tables have `stride` rows:
// `count` of them, or with count < 0 every line up to `end`. Returns -1 on success, else the
// first bad row (counted from 0 for the whole table).
std::int64_t parse(const char* p, const char* end, std::int64_t first, std::int64_t count, std::int64_t stride,
                   int n_cols, const std::vector<Slot>& slots, const Out& out) {
    for (std::int64_t row = first; row < stride && (count < 0 ? p < end : row < first + count); ++row) {
        double* reals = out.reals + row;
        std::int64_t* ints = out.ints + row;
        int field = 0;
        while (true) {
            while (p < end && kind(p) == 1) ++p;
            if (p >= end || *p == '\n') break;
            if (field >= n_cols) return row;
            const Slot& slot = slots[field];
            if (slot.what == Slot::real) {
                double v;
                p = float_field(p, end, v);
                if (p == nullptr || (static_cast<std::size_t>(slot.index) < out.finite && !std::isfinite(v))) return row;
                reals[slot.index * stride] = v;
            } else if (slot.what == Slot::integer) {
                p = int_field(p, end, ints[slot.index * stride]);
                if (p == nullptr) return row;
            } else {
                while (p < end && kind(p) == 0) ++p;
            }
            ++field;
        }
        if (field != n_cols) return row;
        if (p < end) ++p;  // the '\n'
    }
    return -1;
}

//: Tables of fewer rows are parsed in one thread whatever the caller allows (a thread costs ~0.1 ms).
constexpr std::int64_t THREAD_ROWS = std::int64_t{1} << 16;

// `rows` rows of the block [p, end) into out, in two threads when `threads` >= 2 and the table is
// large: split at the first line end after the middle byte, the first half parsed here up to the
// split, the second in a thread that first counts the lines before the split (its first row).
// Each value is parsed the same way whoever parses it: the same table, the same first bad row.
std::int64_t parse_table(const char* p, const char* end, std::int64_t rows, int n_cols, const std::vector<Slot>& slots,
                         const Out& out, int threads) {
    const char* nl = threads >= 2 && rows >= THREAD_ROWS
                         ? static_cast<const char*>(std::memchr(p + (end - p) / 2, '\n', end - (p + (end - p) / 2)))
                         : nullptr;
    if (nl == nullptr) return parse(p, end, 0, rows, rows, n_cols, slots, out);
    const char* split = nl + 1;
    std::int64_t before = 0, late = -1;
    std::thread second;
    try {
        second = std::thread([&] {
            for (const char* q = p; (q = static_cast<const char*>(std::memchr(q, '\n', split - q))) != nullptr; ++q)
                ++before;
            if (before < rows) late = parse(split, end, before, rows - before, rows, n_cols, slots, out);
        });
    } catch (const std::system_error&) {  // no thread to be had (a memory limit): one thread
        return parse(p, end, 0, rows, rows, n_cols, slots, out);
    }
    const std::int64_t early = parse(p, split, 0, -1, rows, n_cols, slots, out);
    second.join();
    if (before >= rows) return parse(p, end, 0, rows, rows, n_cols, slots, out);  // a block of more lines than rows
    return early >= 0 ? early : late;
}

// Calls f(q) for each '\n' at q in [p, end), in order, while f returns true (16 bytes compared
// at a time); returns false when f stopped it.
template <class F>
inline bool each_newline(const char* p, const char* end, F&& f) {
    const __m128i nl = _mm_set1_epi8('\n');
    for (; end - p >= 16; p += 16) {
        auto mask = static_cast<unsigned>(
            _mm_movemask_epi8(_mm_cmpeq_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)), nl)));
        for (; mask != 0; mask &= mask - 1)
            if (!f(p + __builtin_ctz(mask))) return false;
    }
    for (; p < end; ++p)
        if (*p == '\n' && !f(p)) return false;
    return true;
}

// The bytes of a buffer (bytes, bytearray, memoryview, mmap), read-only.
struct View {
    py::buffer_info info;
    explicit View(const py::buffer& b) : info(b.request()) {
        if (info.ndim != 1 || info.itemsize != 1) throw std::invalid_argument("expected a buffer of bytes");
    }
    const char* data() const { return static_cast<const char*>(info.ptr); }
    std::int64_t size() const { return static_cast<std::int64_t>(info.size); }
};

}  // namespace

py::tuple columns(py::buffer block, std::int64_t rows, int n_cols, const std::vector<int>& usecols,
                  const std::vector<int>& int_cols, std::size_t finite, int threads) {
    View view(block);
    if (rows < 0 || n_cols < 1) throw std::invalid_argument("rows must be >= 0 and n_cols >= 1");
    std::vector<Slot> slots(n_cols);
    auto place = [&](const std::vector<int>& cols, Slot::Kind what) {
        for (std::size_t i = 0; i < cols.size(); ++i) {
            if (cols[i] < 0 || cols[i] >= n_cols) throw std::invalid_argument("a column index is out of range");
            if (slots[cols[i]].what != Slot::skip) throw std::invalid_argument("a column is asked for twice");
            slots[cols[i]] = Slot{what, static_cast<std::int32_t>(i)};
        }
    };
    place(usecols, Slot::real);
    place(int_cols, Slot::integer);
    py::array_t<double> reals({static_cast<py::ssize_t>(usecols.size()), static_cast<py::ssize_t>(rows)});
    py::array_t<std::int64_t> ints({static_cast<py::ssize_t>(int_cols.size()), static_cast<py::ssize_t>(rows)});
    const Out out{reals.mutable_data(), finite, ints.mutable_data()};
    std::int64_t bad;
    {
        py::gil_scoped_release release;  // the caller holds `block` unchanged meanwhile
        bad = parse_table(view.data(), view.data() + view.size(), rows, n_cols, slots, out, threads);
    }
    return py::make_tuple(reals, ints, bad);
}

py::tuple line_ends(py::buffer data, std::int64_t start, std::int64_t n) {
    View view(data);
    if (start < 0 || start > view.size() || n < 0) throw std::invalid_argument("start or n out of range");
    const char* p = view.data() + start;
    std::int64_t count = 0;
    if (n > 0) {
        py::gil_scoped_release release;
        each_newline(p, view.data() + view.size(), [&](const char* nl) {
            p = nl + 1;
            return ++count < n;
        });
    }
    return py::make_tuple(static_cast<std::int64_t>(p - view.data()), count);
}

py::tuple odd_lines(py::buffer block, std::int64_t short_len) {
    View view(block);
    const char* line = view.data();
    const char* end = line + view.size();
    std::int64_t blank = -1, item = -1, k = 0;
    auto look = [&](const char* stop, bool newline) {  // the line [line, stop), then the next
        const char* q = line;
        while (q < stop && kind(q) == 1) ++q;
        if (q == stop && blank < 0 && (stop - line) + newline <= short_len) blank = k;
        if (item < 0 && stop - q >= 5 && std::memcmp(q, "ITEM:", 5) == 0) item = k;
        line = stop + 1;
        ++k;
        return blank < 0 || item < 0;
    };
    {
        py::gil_scoped_release release;
        if (each_newline(line, end, [&](const char* nl) { return look(nl, true); }) && line < end) look(end, false);
    }
    return py::make_tuple(blank, item);
}

PYBIND11_MODULE(_textscan, m) {
    m.doc() = "One-pass parsing of whitespace-separated number tables, and line scans (granopack.io)";
    m.def("columns", &columns, py::arg("block"), py::arg("rows"), py::arg("n_cols"), py::arg("usecols"),
          py::arg("int_cols") = std::vector<int>{}, py::arg("finite") = 0, py::arg("threads") = 1,
          "(len(usecols), rows) float64 of the fields `usecols` and (len(int_cols), rows) int64 of the fields "
          "`int_cols` of the first `rows` lines of `block`, and -1; or unfinished arrays and the first row that has "
          "not `n_cols` fields, a needed field that is no number (no integer below 2**53 for `int_cols`), or a "
          "non-finite value in one of the first `finite` of `usecols`; in two threads when `threads` >= 2 and there are "
          "at least 65536 rows.");
    m.def("line_ends", &line_ends, py::arg("data"), py::arg("start"), py::arg("n"),
          "(offset after the n-th '\\n' from `start`, n); or (offset after the last '\\n', the lines found) when "
          "`data` has fewer.");
    m.def("odd_lines", &odd_lines, py::arg("block"), py::arg("short_len"),
          "(first line of at most `short_len` bytes, its end of line counted, with only whitespace; first line "
          "whose first word starts with 'ITEM:'), -1 for none.");
}
