"""The dump reader's hot path: the one-pass parser of atom lines (granopack._textscan) against
Python's own float() as the oracle, its refusals against numpy.loadtxt's messages (the fallback),
and `Lines.block` against reading line by line."""
import numpy as np
import pytest

from factories import dump_frame, write_text
from granopack.errors import InputError
from granopack.io import lammps, read_lammps_dump
from granopack.io.text import Lines

scan = pytest.importorskip("granopack._textscan").columns


def _numbers(rng, n):
    """Numbers written the ways dumps write them: %.17g, %e, integers, signs, tiny and huge."""
    x = rng.normal(scale=10.0 ** rng.integers(-30, 30, n), size=n)
    forms = [lambda v: f"{v:.17g}", lambda v: f"{v:e}", lambda v: f"{v:+.6f}", lambda v: f"{int(v * 1e3)}",
             lambda v: f"{v:.3E}", lambda v: repr(float(v))]
    return [forms[k](v) for k, v in zip(rng.integers(0, len(forms), n), x)]


def test_parsed_values_are_pythons_float_of_every_field():
    rng = np.random.default_rng(3)
    rows, cols = 4000, 7
    words = np.array(_numbers(rng, rows * cols), dtype=object).reshape(rows, cols)
    seps = [" ", "  ", "\t", " \t "]
    text = "".join(seps[k % 4].join(row) + ("\r\n" if k % 5 == 0 else "\n") for k, row in enumerate(words))
    use = [5, 0, 3]
    got, _, bad = scan(text.encode(), rows, cols, use)
    assert bad == -1
    oracle = np.array([[float(w) for w in row] for row in words[:, use]])
    assert got.dtype == np.float64 and np.array_equal(got.T, oracle)  # bit for bit: correctly rounded, as float()


def test_the_last_line_may_lack_its_end_of_line_and_special_values_parse():
    got, _, bad = scan(b"1 inf -nan\n2 -inf 3", 2, 3, [0, 1, 2])
    assert bad == -1 and got[0, 0] == 1 and got[1, 0] == np.inf and np.isnan(got[2, 0]) and got[1, 1] == -np.inf


@pytest.mark.parametrize("block, row", [
    (b"1 2 3\n1 2\n", 1),  # too few fields
    (b"1 2 3 4\n", 0),  # too many
    (b"1 2 x\n", 0),  # a word
    (b"1 +-2 3\n", 0),  # what strtod refuses too
    (b"1 ++2 3\n", 0),
    (b"1 nan(7) 3\n", 0),  # from_chars would take it, Python's float() does not
    (b"1 0x1p3 3\n", 0),  # hexadecimal: not a dump's
    (b"1 2 3\nITEM: TIMESTEP\n", 1),
])
def test_what_it_does_not_take_is_the_row_it_names(block, row):
    assert scan(block, block.count(b"\n"), 3, [0, 1, 2])[2] == row


@pytest.mark.parametrize("line, message", [
    ("1 1 0.5 0.5 0 x0.5", "radius is 'x0.5'; expected a number"),
    ("1 1 0.5 0.5 0", "has 5 fields; 'ITEM: ATOMS' names 6"),
    ("1 1 0.5 0.5 0 0.5 9", "has 7 fields; 'ITEM: ATOMS' names 6"),
    ("1 1 0.5 +-0.5 0 0.5", "y is '+-0.5'; expected a number"),
])
def test_a_bad_atom_line_gets_the_same_message_with_and_without_the_parser(tmp_path, monkeypatch, line, message):
    pos = np.array([[1.5, 1.5], [3.5, 3.5]])
    text = dump_frame(pos, np.array([0.5, 0.5]), (0, 0), (5, 5)).splitlines(keepends=True)
    text[-1] = line + "\n"  # the second atom's line (line 11)
    path = write_text(tmp_path / "bad.dump", "".join(text))
    with pytest.raises(InputError) as compiled:
        list(read_lammps_dump(path))
    monkeypatch.setattr(lammps, "_scan_columns", None)
    with pytest.raises(InputError) as fallback:
        list(read_lammps_dump(path))
    assert str(compiled.value) == str(fallback.value)
    assert str(compiled.value) == f"{path}, frame 0 (timestep 0), line 11: atom line {line!r}: {message}"


def test_the_parser_and_the_fallback_read_the_same_packings(tmp_path, monkeypatch):
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 40, (500, 2))
    text = "".join(dump_frame(pos + k * 0.01, np.full(500, 0.3) + 0.1 * (np.arange(500) % 2), (0, 0), (41, 41),
                              timestep=k, types=1 + np.arange(500) % 2) for k in range(3))
    path = write_text(tmp_path / "ok.dump", text.replace(" ", "\t", 50))
    fast = list(read_lammps_dump(path))
    monkeypatch.setattr(lammps, "_scan_columns", None)
    slow = list(read_lammps_dump(path))
    for a, b in zip(fast, slow, strict=True):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)
        assert np.array_equal(a.ids, b.ids) and np.array_equal(a.types, b.types)


@pytest.mark.parametrize("tail", ["\n", "", "\r\n"])
def test_block_gives_the_lines_readline_gives(tmp_path, tail):
    lines = [f"{k} {'x' * (k % 97)}" for k in range(20_000)]
    path = tmp_path / "t.txt"
    path.write_bytes(("\n".join(lines) + tail).encode())
    with Lines(path) as a, Lines(path) as b:
        a.readline()
        b.readline()
        got, count = a.block(12_345)
        assert count == 12_345 and got == b"".join(b.readlines(12_345)) and a.line == b.line
        assert a.readline() == b.readline()  # the position after the block is the next line's
        got, count = a.block(10**6)  # past the end: what is left, the last line counted without its end
        rest = b.readlines(10**6)
        assert count == len(rest) == 20_000 - 12_347 and got == b"".join(rest)
        assert a.readline() == b"" and a.line == b.line


#: Fields a dump may hold that are hard to round: subnormals, the smallest normal and its
#: neighbours, halfway cases past 17 digits, huge and tiny exponents, '+', leading zeros.
ADVERSARIAL = [
    "4.9e-324", "5e-324", "2.4703282292062328e-324", "2.2250738585072011e-308", "2.2250738585072012e-308",
    "2.2250738585072014e-308", "1e-310", "1.7976931348623157e308", "1.7976931348623158e+308", "9007199254740993",
    "9007199254740992.5", "0.1000000000000000055511151231257827", "0.30000000000000004", "123456789012345678901234567890",
    "1e007", "1E+05", "+1.5", "+.5", "-0.0", "0e0", "007.250", "-000123", ".5", "5.", "1e-400", "6510.199285403182",
    "3847.444796692952", "0.000000000000000000000000000000000000001", "8.98846567431158e307", "1.00000000000000011102230246251565404236316680908203125",
]


def test_adversarial_fields_are_pythons_float_or_left_to_the_fallback(tmp_path):
    rng = np.random.default_rng(11)
    words = ADVERSARIAL + [f"{v:.17g}" for v in rng.normal(size=200) * 10.0 ** rng.integers(-300, 300, 200)]
    taken = 0
    for w in words:
        got, _, bad = scan(f"{w}\n".encode(), 1, 1, [0])
        if bad < 0:
            taken += 1
            assert got[0, 0].tobytes() == np.float64(float(w)).tobytes(), w
    assert taken >= len(words) - 3  # the parser reads nearly all of them itself (not '1e-400': underflow)
    # through the reader every field (the parser's or the fallback's) is Python's float(), bit for bit
    n = len(words)
    pos = np.column_stack([np.full(n, 1.0), 1.0 + np.arange(n)])
    text = dump_frame(pos, np.full(n, 0.25), (0, 0), (2, n + 1), columns=("id", "type", "x", "y", "radius", "vx"),
                      extra={"vx": np.zeros(n)})
    lines = text.splitlines(keepends=True)
    head = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")) + 1
    for k, w in enumerate(words):
        lines[head + k] = f"{k + 1} 1 1.0 {k + 1.0} 0.25 {w}\n"
    (packing,) = read_lammps_dump(write_text(tmp_path / "adversarial.dump", "".join(lines)), keep_columns=True)
    oracle = np.array([float(w) for w in words])
    assert np.array_equal(packing.extra["vx"].view(np.int64), oracle.view(np.int64))


@pytest.mark.parametrize("word, value", [
    ("7", 7), ("+7", 7), ("007", 7), ("-3", -3), ("-0", 0), ("11.000000", 11), ("1.1e1", 11), ("1e3", 1000),
    ("9007199254740991", 2**53 - 1), ("-9007199254740991", 1 - 2**53),
])
def test_integer_columns_take_integers_and_integral_floats(word, value):
    reals, whole, bad = scan(f"0.5 {word} 2\n".encode(), 1, 3, [0], [1, 2])
    assert bad == -1 and whole.dtype == np.int64 and whole.tolist() == [[value], [2]] and reals[0, 0] == 0.5


@pytest.mark.parametrize("word", ["1.5", "9007199254740992", "-9007199254740992", "1e300", "99999999999999999999",
                                  "inf", "nan", "x", "+-1", "0x10", "1_000"])
def test_integer_columns_refuse_what_is_no_exact_integer(word):
    assert scan(f"0.5 1\n0.5 {word}\n".encode(), 2, 2, [0], [1])[2] == 1


def test_only_the_first_finite_columns_must_be_finite():
    block = b"1 2 nan\n3 inf 4\n"
    assert scan(block, 2, 3, [0, 2, 1], [], 1)[2] == -1  # only column 0 checked
    assert scan(block, 2, 3, [0, 2, 1], [], 2)[2] == 0  # column 2: nan in row 0
    assert scan(block, 2, 3, [0, 1, 2], [], 2)[2] == 1  # column 1: inf in row 1


def test_line_scans_agree_with_python():
    rng = np.random.default_rng(2)
    pieces = [b"1 2 3", b"", b"   ", b"\t\r", b" " * 20, b"ITEM: TIMESTEP", b"  ITEM: ATOMS x", b"ITEM", b"4 ITEM: 5"]
    textscan = pytest.importorskip("granopack._textscan")
    for _ in range(300):
        lines = [pieces[k] for k in rng.integers(0, len(pieces), rng.integers(0, 12))]
        block = b"\n".join(lines) + (b"\n" if rng.random() < 0.5 else b"")
        split = lammps._split(block)
        short = int(rng.integers(0, 20))
        blank = next((k for k, b in enumerate(split) if len(b) <= short and not b.strip()), -1)
        item = next((k for k, b in enumerate(split) if b.lstrip().startswith(b"ITEM:")), -1)
        assert textscan.odd_lines(block, short) == (blank, item)
        start = int(rng.integers(0, len(block) + 1))
        n = int(rng.integers(0, 14))
        ends = [k + 1 for k in range(start, len(block)) if block[k] == 10]
        found = min(n, len(ends))
        assert textscan.line_ends(block, start, n) == (ends[found - 1] if found else start, found)


def test_short_numbers_near_the_limits_of_the_exact_path_are_pythons_float():
    """Digit counts around 2**53 (16 digits) and 19, exponents around ±22, leading and trailing
    zeros, '.5' and '5.' forms: where the parser's own exact path ends and from_chars takes over."""
    rng = np.random.default_rng(7)
    words = []
    for _ in range(30_000):
        digits = "".join(map(str, rng.integers(0, 10, int(rng.integers(1, 22)))))
        e = int(rng.integers(-26, 27))
        form = int(rng.integers(0, 5))
        cut = int(rng.integers(0, len(digits) + 1))
        words.append([digits, f"{digits[:cut]}.{digits[cut:]}", f"{digits}e{e}", f"-{digits[:1]}.{digits[1:]}E{e:+d}",
                      f"9007199254740{digits[:3]}"][form])
    got, _, bad = scan(("\n".join(words) + "\n").encode(), len(words), 1, [0])
    assert bad == -1
    assert np.array_equal(got[0].view(np.int64), np.array([float(w) for w in words]).view(np.int64))


def test_readers_interleaved_in_a_thread_or_run_in_threads_read_their_own_frames(tmp_path):
    """An atom block is a view of the thread's kept read buffer: each frame must be parsed before
    the next block is read, whichever file it comes from."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(9)
    paths = []
    for f in range(2):
        n = 3000 + 1000 * f
        text = "".join(dump_frame(rng.uniform(0, 60, (n, 2)), np.full(n, 0.3), (0, 0), (61, 61), timestep=k)
                       for k in range(4))
        paths.append(write_text(tmp_path / f"d{f}.dump", text))
    alone = [[p.positions.copy() for p in read_lammps_dump(path)] for path in paths]
    a, b = (read_lammps_dump(path) for path in paths)
    for k in range(4):
        assert np.array_equal(next(a).positions, alone[0][k]) and np.array_equal(next(b).positions, alone[1][k])
    with ThreadPoolExecutor(4) as pool:
        runs = list(pool.map(lambda path: [p.positions for p in read_lammps_dump(path)], paths * 4))
    for k, run in enumerate(runs):
        assert all(np.array_equal(x, y) for x, y in zip(run, alone[k % 2], strict=True))


@pytest.mark.parametrize("chunk_max", [1 << 24, 1 << 12])
def test_a_block_longer_than_the_first_read_grows_its_buffer(tmp_path, monkeypatch, chunk_max):
    """Lines longer than the first read's guess (80 bytes per line), and blocks larger than the
    buffer kept per thread (a small `_CHUNK_MAX`): the lines readline gives, and the position after them."""
    from granopack.io import text

    monkeypatch.setattr(text, "_CHUNK_MAX", chunk_max)
    lines = [f"{k} {'y' * (100 + k % 300)}\n" for k in range(6000)]
    path = tmp_path / "long.txt"
    path.write_bytes("".join(lines).encode())
    with Lines(path) as a:
        for n in (1, 2500, 3000, 10**6):
            got, count = a.block(n)
            first = sum(len(x) for x in lines[: a.line - count])
            assert bytes(got) == "".join(lines[a.line - count:a.line]).encode() and count == min(n, 6000 - (a.line - count))
            assert a.tell() == first + len(got)
        assert a.readline() == b""


def _midpoints(rng, n):
    """Decimal words of exact midpoints (2m + 1) / 2^j between the adjacent float64 m / 2^(j - 1)
    and (m + 1) / 2^(j - 1) (2**52 <= m < 2**53; ties: the even m wins), each with the decimals
    one unit of its last digit below and above: 17 to 20 digits, j of them after the point."""
    words = []
    for _ in range(n):
        m = int(rng.integers(2**52, 2**53))
        j = int(rng.integers(1, 5))
        digits = (2 * m + 1) * 5**j  # (2m + 1) / 2^j = digits / 10^j, exactly
        for d in (digits - 1, digits, digits + 1):
            text = str(d)
            words.append(f"{text[:-j]}.{text[-j:]}")
    return words


def test_long_decimals_of_the_exact_division_path_are_pythons_float():
    """16 to 19 significant digits (integers above 2**53, the %.17g and repr forms) and a point:
    the parser's exact division (a guess moved to the nearest float64 by 128-bit comparisons),
    on random words, on exact ties between two float64 and beside them; and the 8-digit steps
    of the digit scan on every length and position of the point."""
    rng = np.random.default_rng(17)
    words = _midpoints(rng, 3000)
    for _ in range(20_000):
        digits = str(int(rng.integers(10**15, 10**19, dtype=np.uint64)))
        cut = int(rng.integers(0, len(digits) + 1))
        words.append(f"{digits[:cut]}.{digits[cut:]}")
        words.append(repr(float(rng.uniform(0, 10.0 ** rng.integers(-6, 19)))))
        words.append(f"{rng.normal() * 10.0 ** rng.integers(-5, 16):.17g}")
    words += [f"{'1' * k}.{'2' * j}" for k in range(0, 20) for j in range(0, 20) if k + j > 0]
    got, _, bad = scan((" \n".join(words) + "\n").encode(), len(words), 1, [0])
    assert bad == -1
    assert np.array_equal(got[0].view(np.int64), np.array([float(w) for w in words]).view(np.int64))
    ties = [w for k, w in enumerate(words[:9000]) if k % 3 == 1]
    below = np.array([float(w) for w in ties])
    assert np.count_nonzero(below.view(np.int64) % 2 == 0) == len(ties)  # each tie went to the even one


@pytest.mark.parametrize("keep_max, kept", [(1 << 27, True), (1 << 16, False)])
def test_a_block_larger_than_the_first_read_reuses_the_kept_buffer_up_to_keep_max(tmp_path, monkeypatch, keep_max, kept):
    """A block that outgrows the first read (`_CHUNK_MAX`) is read into one buffer, kept for the
    thread's next block when it is at most `_KEEP_MAX` bytes (no fresh memory to fault in frame
    after frame), so the next file's block of the same size lands in the same buffer."""
    from granopack.io import text

    monkeypatch.setattr(text, "_CHUNK_MAX", 1 << 12)
    monkeypatch.setattr(text, "_KEEP_MAX", keep_max)
    monkeypatch.setattr(text, "_CHUNKS", type(text._CHUNKS)())  # this test's own thread buffer
    lines = [f"{k} {'x' * (40 + k % 50)}\n" for k in range(5000)]
    path = tmp_path / "big.txt"
    path.write_bytes("".join(lines).encode())
    buffers = []
    for _ in range(2):
        with Lines(path) as a:
            got, count = a.block(5000)
            assert count == 5000 and bytes(got) == "".join(lines).encode()
            buffers.append(got.obj)
    assert (buffers[0] is buffers[1]) == kept and (text._CHUNKS.buffer is buffers[1]) == kept


def test_two_threads_parse_the_same_table_and_name_the_same_first_bad_row():
    """A large table (>= 65 536 rows) split at a line end and parsed in two threads: the same
    values bit for bit as one thread, and the same first bad row wherever the bad rows are
    (first half, second half, both, the row at the split)."""
    rng = np.random.default_rng(21)
    rows = 70_000
    words = [f"{k + 1} {k % 3 + 1} {v!r} {w:.17g} 0 {rng.uniform(0.2, 0.5):.6f}"
             for k, (v, w) in enumerate(zip(rng.uniform(0, 1e4, rows).tolist(), rng.normal(size=rows).tolist()))]
    block = ("\n".join(words) + "\n").encode()
    one = scan(block, rows, 6, [2, 3, 4, 5], [0, 1], 4, 1)
    two = scan(block, rows, 6, [2, 3, 4, 5], [0, 1], 4, 2)
    assert one[2] == two[2] == -1
    assert np.array_equal(one[0].view(np.int64), two[0].view(np.int64)) and np.array_equal(one[1], two[1])
    assert np.array_equal(one[0][0], [float(w.split()[2]) for w in words])
    middle = block[: len(block) // 2].count(b"\n")  # the row the split falls in
    for bad in ([10], [60_000], [40_000, 65_000], [middle], [middle + 1], [middle - 1, middle + 2], [rows - 1]):
        broken = list(words)
        for k in bad:
            broken[k] = broken[k].replace(" 0 ", " x ")
        text = ("\n".join(broken) + "\n").encode()
        assert scan(text, rows, 6, [2, 3, 4, 5], [0, 1], 4, 2)[2] == scan(text, rows, 6, [2, 3, 4, 5], [0, 1], 4, 1)[2] == min(bad)
    short = block[: block.rindex(b"\n", 0, len(block) - 1) + 1]  # a line fewer than the rows asked for
    assert scan(short, rows, 6, [2], [], 0, 2)[2] == scan(short, rows, 6, [2], [], 0, 1)[2] == rows - 1


def test_a_large_frame_reads_the_same_with_the_parser_in_one_or_two_threads(tmp_path, monkeypatch):
    rng = np.random.default_rng(22)
    n = 70_000
    pos = rng.uniform(0, 100, (n, 2))
    path = write_text(tmp_path / "large.dump", dump_frame(pos, np.full(n, 0.1), (0, 0), (100, 100)))
    got = []
    for threads in (1, 2):
        monkeypatch.setattr(lammps, "_PARSE_THREADS", threads)
        (packing,) = read_lammps_dump(path)
        got.append(packing)
    assert np.array_equal(got[0].positions.view(np.int64), got[1].positions.view(np.int64))
    assert np.array_equal(got[0].ids, got[1].ids) and np.array_equal(got[0].radii, got[1].radii)
