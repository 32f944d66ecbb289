"""Product bugs the hardening work found, one test each, in-process (the corpus tests run the same
inputs through the console script). Each test failed before its fix."""
import gzip
import time
import warnings

import pytest

from granopack import InputError
from granopack.io import TruncatedFrameWarning, read_lammps_dump

FRAME = """ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
{n}
ITEM: BOX BOUNDS pp pp pp
0.0 4.0
0.0 4.0
-0.5 0.5
ITEM: ATOMS id type x y z radius
3 1 1.0 3.0 0.0 1.0
1 1 1.0 1.0 0.0 1.0
4 2 3.0 3.0 0.0 1.0
2 2 3.0 1.0 0.0 1.0
"""


def test_a_header_claiming_1e11_atoms_is_a_truncated_frame_not_a_hang(tmp_path):
    # was: readlines(n) built a list of n entries before looking at the end of the file
    path = tmp_path / "huge.dump"
    path.write_text(FRAME.format(n=10**11))
    start = time.perf_counter()
    with pytest.warns(TruncatedFrameWarning, match="the file ends after 4 of 100000000000 atom lines"):
        assert list(read_lammps_dump(path)) == []
    with pytest.raises(InputError, match="truncated"):
        list(read_lammps_dump(path, truncated="error"))
    assert time.perf_counter() - start < 5


def test_a_corrupt_gzip_stream_is_an_input_error(tmp_path):
    # was: zlib.error escaped as a traceback
    path = tmp_path / "bad.dump.gz"
    path.write_bytes(b"\x1f\x8b\x08\x00" + b"garbage that is not deflate" * 3)
    with pytest.raises(InputError, match="cannot read .*bad.dump.gz"):
        list(read_lammps_dump(path))
    frames = "".join(FRAME.format(n=4).replace("100", str(17 * k)).replace("1.0 0.0 1.0", f"1.{k:04d} 0.0 1.0")
                     for k in range(2000))
    good = gzip.compress(frames.encode())
    half = len(good) // 2
    path.write_bytes(good[:half] + bytes(64) + good[half + 64:])  # damaged in the middle
    with pytest.raises(InputError, match="bad.dump.gz"), warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedFrameWarning)
        list(read_lammps_dump(path))


@pytest.mark.parametrize("columns", ["id type x y z radius", "id type x y z radius vx"])
def test_an_atom_line_with_an_extra_field_is_refused(tmp_path, columns):
    # was: loadtxt(usecols=...) ignored fields past the used ones, so the line was accepted
    extra = " 0.0" if columns.endswith("vx") else ""
    text = FRAME.format(n=4).replace("ATOMS id type x y z radius", "ATOMS " + columns)
    lines = text.splitlines()
    lines[9:13] = [line + extra for line in lines[9:13]]
    lines[12] += " 7.0"
    path = tmp_path / "long.dump"
    path.write_text("\n".join(lines) + "\n")
    n_fields = len(columns.split())
    with pytest.raises(InputError, match=f"line 13: atom line .*has {n_fields + 1} fields; 'ITEM: ATOMS' names {n_fields}"):
        list(read_lammps_dump(path))


def test_a_dump_whose_only_frame_is_truncated_gives_one_line_naming_the_truncation(tmp_path, capsys):
    # was: a warning line, then "no complete frames selected (--frames ::)" on a second line
    from granopack.cli import main

    path = tmp_path / "cut.dump"
    path.write_text(FRAME.format(n=4)[:-40])
    assert main(["analyze", str(path), "-o", str(tmp_path / "out.h5")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "warning" not in err
    assert "no complete frames selected in" in err and "the last frame is truncated (the file ends after 2 of 4" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.dump"]


def test_an_uncreatable_plot_folder_is_refused_before_anything_is_written(tmp_path, capsys):
    # was: out.h5 written, then exit 2 when the PNG folder could not be made
    from granopack.cli import main
    from datafiles import SQUARE4

    (tmp_path / "afile").write_text("")
    argv = ["analyze", str(SQUARE4), "-o", str(tmp_path / "out.h5"), "--plot", str(tmp_path / "afile" / "plots")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "afile is not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_any_os_error_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    # was: only FileNotFoundError & co. were caught; ENOSPC from a writer was a traceback
    import errno

    import granopack.cli.analyze as analyze
    from granopack.cli import main
    from datafiles import SQUARE4

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "plots" / "p_phi.png"))

    monkeypatch.setattr(analyze, "write_plots", full)
    assert main(["analyze", str(SQUARE4), "--plot", str(tmp_path / "plots")]) == 2
    err = capsys.readouterr().err
    assert err == f"granopack analyze: error: No space left on device: {tmp_path / 'plots' / 'p_phi.png'}\n"


def test_histograms_of_a_perfect_lattice(capsys):
    # was: numpy refused 50 bins over a spread of 1e-16 ("Too many bins for data range"), so
    # `granopack analyze --plot` of a lattice was a traceback
    from factories import hexagonal_lattice
    from granopack.io import Packing
    from granopack.stats import measure, pool

    pos, rad, box = hexagonal_lattice(10, 10)
    pooled = pool([measure(Packing(pos, rad, [1] * len(rad), range(len(rad)), box))])
    h = pooled.p_phi(bins=50)
    assert h.density.sum() * (h.edges[1] - h.edges[0]) == pytest.approx(1.0)
    assert pooled.p_s(bins=50).edges.size == 51


def test_identical_disks_message_has_plain_numbers(tmp_path):
    # was: "centre (np.float64(10.0), np.float64(10.0))" under NumPy 2
    from granopack.io import read_plain
    from granopack.stats import measure

    path = tmp_path / "same.txt"
    path.write_text("7 10.0 10.0 2.9\n7 10.0 10.0 2.9\n7 20.0 10.0 2.9\n")
    with pytest.raises(InputError, match=r"same disk \(centre \(10\.0, 10\.0\), radius 2\.9\)"):
        measure(next(read_plain(path)))


@pytest.mark.parametrize("spec", ["delta:1e308", "exponential:1e300", "delta:1e6"])
def test_gaps_far_larger_than_the_radii_are_refused_not_an_endless_cell(spec):
    # was: each cell drew neighbours until its 2π filled: ~1e300 of them, until the OOM killer
    from granopack.cli.model import parse_gaps
    from granopack.granocentric import simulate

    start = time.perf_counter()
    with pytest.raises(InputError, match="the gaps are too large for the radii: a cell would need about"):
        simulate(parse_gaps(spec, unit="length").law, samples=1000, seed=0)
    assert time.perf_counter() - start < 5
    simulate(parse_gaps("delta:1000", unit="length").law, samples=200, seed=0)  # 23 radii apart: still a cell


def test_a_campaign_file_nested_too_deeply_is_an_input_error(tmp_path):
    # was: tomllib's RecursionError escaped as a traceback
    from granopack.campaign import load

    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(InputError, match="not valid TOML: values nested too deeply"):
        load(path)


def test_a_cut_final_dump_is_an_engine_failure_not_stop_iteration(tmp_path):
    # was: RunResult.packing() did next() on a reader that skipped the truncated frame, so a
    # full disk during an engine's last write came out as a bare StopIteration
    from granopack.engines import GrowthParameters
    from granopack.runners import RunResult
    from granopack.runners.base import EngineFailedError, verify_packing

    dump = tmp_path / "final.dump"
    dump.write_text(FRAME.format(n=4)[:-40])
    result = RunResult("lammps", GrowthParameters(n=300, phi=0.5), tmp_path, tmp_path / "in.ls", tmp_path / "log.lammps",
                       dump, ("lmp",), 0, 1.0)
    with pytest.raises(InputError, match="the last frame is truncated"):
        verify_packing(result)
    dump.write_text("")
    with pytest.raises((InputError, EngineFailedError), match="final.dump"):
        verify_packing(result)


def test_an_atom_line_holding_item_is_a_field_error_not_a_runtime_error(tmp_path):
    # found by the fuzzer: 'ITEM:' inside (not at the start of) an atom line made the reader's
    # next() raise StopIteration inside a generator, i.e. RuntimeError
    path = tmp_path / "item.dump"
    path.write_text(FRAME.format(n=4).replace("3 1 1.0 3.0", "3 ITEM: 1.0 3.0"))
    with pytest.raises(InputError, match="line 10: atom line '3 ITEM: 1.0 3.0 0.0 1.0': type is 'ITEM:'"):
        list(read_lammps_dump(path))


@pytest.mark.parametrize("column, value", [("frame", "1e30"), ("id", "1e30"), ("id", "9007199254740993")])
def test_integers_beyond_2_53_are_refused_not_cast_to_garbage(tmp_path, column, value):
    # found by the fuzzer: a frame label or id of 1e30 was cast to int64 (RuntimeWarning, garbage);
    # ids parsed as float64 are exact only up to 2**53
    from granopack.io import read_plain

    path = tmp_path / "big.txt"
    row = {"frame": "7", "id": "1", "x": "1.0", "y": "1.0", "r": "0.5", column: value}
    path.write_text("frame id x y r\n" + " ".join(row.values()) + "\n7 2 3.0 1.0 0.5\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match=f": {column} .* is too large; expected an integer below 2\\*\\*53"):
            list(read_plain(path))
    dump = tmp_path / "big.dump"
    dump.write_text(FRAME.format(n=4).replace("\n3 1 1.0", "\n1e30 1 1.0"))
    with pytest.raises(InputError, match="line 10: id 1e\\+30 is too large"):
        list(read_lammps_dump(dump))
