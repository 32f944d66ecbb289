"""`granopack analyze` end to end: summary, JSON, HDF5 output, plots, jobs, errors, progress bar."""
import fcntl
import json
import math
import os
import pty
import struct
import subprocess
import sys
import termios
import threading
from pathlib import Path

import numpy as np
import pytest

from datafiles import NO_RADIUS, SQUARE4, SQUARE4_WALLS, TRUNCATED
from factories import dump_frame, hexagonal_lattice, square_lattice, write_text
from granopack.cli import main
from granopack.stats import SUMMARY_KEYS
from granopack.store import read_analysis, read_gaps

GRANOPACK = Path(sys.executable).with_name("granopack")
KEYS = set(SUMMARY_KEYS)


def hex_dump(path, gaps=(0.0, 0.3), nx=6, ny=6, radius=1.0):
    """A multi-frame dump of hexagonal lattices, one lattice gap per frame."""
    text = ""
    for k, g in enumerate(gaps):
        pos, rad, box = hexagonal_lattice(nx, ny, radius=radius, gap=g)
        text += dump_frame(pos, rad, box.lo, box.hi, timestep=k)
    return write_text(path, text)


def flat(summary):
    """A summary with its nested dicts (s_max_rs_by_pair) flattened and null as NaN, for pytest.approx."""
    out = {}
    for k, v in summary.items():
        for sub, x in (v.items() if isinstance(v, dict) else [(None, v)]):
            out[k if sub is None else f"{k}.{sub}"] = math.nan if x is None else x
    return out


def hex_phi(g, r=1.0):
    return math.pi * r * r / (math.sqrt(3) / 2 * (2 * r + g) ** 2)


def run_json(capsys, *argv):
    assert main(["analyze", *map(str, argv), "--json"]) == 0
    out, err = capsys.readouterr()
    assert out.count("\n") == 1
    return json.loads(out), err


def test_json_summary_against_the_lattice_oracle(tmp_path, capsys):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.0, 0.3))
    got, err = run_json(capsys, dump)
    assert set(got) == KEYS
    a, b = hex_phi(0.0), hex_phi(0.3)
    assert got["phi_mean"] == pytest.approx((a + b) / 2, rel=1e-12)
    assert got["phi_var"] == pytest.approx(((a - b) / 2) ** 2, rel=1e-9)
    assert got["s_mean_rs"] == pytest.approx(0.15, rel=1e-12)
    assert got["s_std_rs"] == pytest.approx(0.15, rel=1e-9)
    assert got["n_mean"] == 6.0 and got["n_particles"] == 72 and got["n_frames"] == 2
    assert err == ""


def test_table_output(tmp_path, capsys):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.0,))
    assert main(["analyze", str(dump)]) == 0
    out, _ = capsys.readouterr()
    lines = out.splitlines()
    assert [ln.split()[0] for ln in lines] == ["phi_mean", "phi_var", "phi_global", "s_mean", "s_std", "s_max", "s_max",
                                               "s_max", "s_max", "knee", "p_z", "contact", "Θ_j", "Θ_j", "psi6", "psi6",
                                               "Q6", "isotropy", "n_mean", "particles", "empty", "frames"]
    assert float(lines[0].split()[-1]) == pytest.approx(math.pi / math.sqrt(12), rel=1e-5)
    assert lines[-3].split()[-1] == "36" and lines[-2].split()[-1] == "0" and lines[-1].split()[-1] == "1"


def test_files_and_frames_pool_and_select(tmp_path, capsys):
    a = hex_dump(tmp_path / "a.dump", gaps=(0.0, 0.2, 0.4))
    b = hex_dump(tmp_path / "b.dump", gaps=(0.6,))
    got, _ = run_json(capsys, a, b, "--frames=-2:")
    # a's last two frames (0.2, 0.4) and b's only frame (0.6)
    assert got["n_frames"] == 3
    assert got["phi_mean"] == pytest.approx(np.mean([hex_phi(g) for g in (0.2, 0.4, 0.6)]), rel=1e-12)
    assert got["s_mean_rs"] == pytest.approx(0.4, rel=1e-12)


def test_output_file_and_read_gaps(tmp_path, capsys):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.1, 0.5), radius=2.0)
    out = tmp_path / "res.h5"
    got, _ = run_json(capsys, dump, "-o", out, "--length-unit", "mm")
    m = read_gaps(out)
    gaps, r_small = m.gaps, m.r_small
    assert r_small == 2.0
    np.testing.assert_allclose(np.sort(gaps), np.repeat([0.1, 0.5], 108), rtol=1e-12)
    back = read_analysis(out)
    assert flat(back.pooled.summary()) == pytest.approx(flat(got), nan_ok=True)
    assert back.parameters["frames"] == "::" and back.parameters["length_unit"] == "mm"
    assert back.pooled.length_unit == "mm"


def test_plots_are_pngs(tmp_path, capsys):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.0, 0.3))
    plots = tmp_path / "plots"
    run_json(capsys, dump, "--plot", plots)
    for name in ("p_phi.png", "p_s.png"):
        data = (plots / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_jobs_give_the_oracle_values(tmp_path, capsys):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.0, 0.1, 0.2, 0.3, 0.4))
    got, _ = run_json(capsys, dump, "--jobs", "2")
    assert got["phi_mean"] == pytest.approx(np.mean([hex_phi(g) for g in (0.0, 0.1, 0.2, 0.3, 0.4)]), rel=1e-12)
    assert got["n_frames"] == 5


def test_radius_map_and_region(tmp_path, capsys):
    got, _ = run_json(capsys, NO_RADIUS, "--radius-map", "1=0.5,2=0.5")
    assert got["phi_mean"] == pytest.approx(math.pi * 0.25 / 4)
    pos, rad, _ = square_lattice(10, 10, radius=0.8, gap=0.4)
    dump = write_text(tmp_path / "walls.dump", dump_frame(pos, rad, (0, 0), (20, 20), flags="ff ff pp"))
    got, _ = run_json(capsys, dump, "--region", "inner=0.3")
    assert got["n_particles"] == 16 and got["phi_mean"] == pytest.approx(math.pi * 0.64 / 4)
    got, _ = run_json(capsys, SQUARE4_WALLS)
    assert got["n_particles"] == 4 and got["phi_mean"] == pytest.approx(math.pi / 4)


def test_truncated_frame_warns_in_one_line_and_json_stays_clean(capsys):
    got, err = run_json(capsys, TRUNCATED)
    assert got["n_frames"] == 1
    assert err.splitlines() == [
        f"granopack analyze: warning: {TRUNCATED}, frame 1 (timestep 200), line 14: the last frame is truncated "
        "(the file ends after 2 of 4 atom lines); skipped it"
    ]


@pytest.mark.parametrize("argv, message", [
    (["missing.dump"], "granopack analyze: error: missing.dump: no such file"),
    ([str(SQUARE4), "--frames", "a:b"], "argument --frames: frames 'a:b'; expected integers"),
    ([str(SQUARE4), "--frames", "10:"], f"{SQUARE4} has 3 complete frames (0 to 2); --frames 10: selects none of them"),
    ([str(SQUARE4), "--region", "inner=2"], "argument --region: region 'inner=2': the fraction must be in (0, 1]"),
    ([str(SQUARE4), "--radius-map", "1:2"], "argument --radius-map: radius map '1:2'; expected TYPE=RADIUS"),
    ([str(SQUARE4), "--radius-map", "1=1", "--radius-column", "radius"], "not allowed with argument"),
    ([str(NO_RADIUS)], "no 'radius' or 'diameter' column"),
    ([str(SQUARE4), "--radius-column", "c_r"], "unknown radius column 'c_r'"),
    ([str(SQUARE4), "-o", "/nonexistent/dir/out.h5"], "-o /nonexistent/dir/out.h5: folder /nonexistent/dir does not exist"),
    ([str(SQUARE4), "--jobs", "0"], "argument --jobs: expected >= 1, got 0"),
    ([str(SQUARE4), "--plot", str(SQUARE4)], "--plot .* is a file"),
])
def test_user_errors_exit_2_with_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse errors exit from parse_args
        code = main(["analyze", *argv])
        raise SystemExit(code)
    assert exc.value.code == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    import re
    assert re.search(re.escape(message) if "*" not in message else message, err), err


def test_real_console_script_error_and_success(tmp_path):
    bad = subprocess.run([str(GRANOPACK), "analyze", str(tmp_path / "nope.dump")], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == f"granopack analyze: error: {tmp_path / 'nope.dump'}: no such file\n"
    garbage = write_text(tmp_path / "g.dump", "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
                         "ITEM: ATOMS id x y radius\n1 0.5 0.5 0.1\n2 0.2 zz 0.1\n")
    bad = subprocess.run([str(GRANOPACK), "analyze", str(garbage)], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == f"granopack analyze: error: {garbage}, frame 0 (timestep 0), line 11: atom line '2 0.2 zz 0.1': y is 'zz'; expected a number\n"
    ok = subprocess.run([str(GRANOPACK), "analyze", str(SQUARE4), "--json"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and set(json.loads(ok.stdout)) == KEYS
    assert ok.stderr == ""  # no progress bar: stderr is not a terminal


def test_progress_bar_only_on_a_terminal(tmp_path):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.0, 0.1, 0.2))
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # else tqdm sees 0 columns
    chunks = []

    def drain():
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    proc = subprocess.Popen([str(GRANOPACK), "analyze", str(dump), "--json"], stdout=subprocess.PIPE,
                            stderr=slave, text=True)
    out, _ = proc.communicate(timeout=120)
    os.close(slave)
    reader.join(10)
    os.close(master)
    assert proc.returncode == 0
    assert json.loads(out)["n_frames"] == 3  # stdout: the JSON only
    assert b"frame" in b"".join(chunks)  # tqdm's bar ("analyze: ... 3/? frame") went to the terminal


def test_mdanalysis_backend_through_the_cli(tmp_path, capsys):
    dump = hex_dump(tmp_path / "hex.dump", gaps=(0.0, 0.3))
    native, _ = run_json(capsys, dump)
    mda, _ = run_json(capsys, dump, "--backend", "mdanalysis")
    assert flat(mda) == pytest.approx(flat(native), rel=1e-12, nan_ok=True)
