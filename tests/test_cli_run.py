"""`granopack run`: a real engine run, checked, analysed and stored; failures with the log tail."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from granopack.cli import main
from granopack.cli.run import JSON_KEYS
from granopack.contacts import max_overlap
from granopack.io import read_lammps_dump
from granopack.parameters import PHI_LOCAL_TOLERANCE
from granopack.store import read_analysis

GRANOPACK = Path(sys.executable).with_name("granopack")
pytestmark = pytest.mark.skipif(not Path("/usr/bin/lmp").exists(), reason="Debian's lammps is not installed")


def test_run_json_through_main(tmp_path, capsys):
    out_dir = tmp_path / "run"
    argv = ["run", "--engine", "lammps", "--n", "400", "--phi", "0.742", "--mu", "0.5", "--seed", "7",
            "--growth-steps", "10000", "-o", str(out_dir), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(JSON_KEYS) <= set(out)
    assert out["engine"] == "lammps" and out["n_particles"] == 400
    # the numbers are those of final.dump, checked independently here
    packing = next(read_lammps_dump(out_dir / "final.dump"))
    assert out["phi_global"] == pytest.approx(np.pi * np.sum(packing.radii**2) / packing.box.area, rel=1e-15)
    assert abs(out["phi_global"] - 0.742) < 1e-6
    assert out["max_overlap_rs"] == pytest.approx(
        max_overlap(packing.positions, packing.radii, packing.box) / 29.0, rel=1e-12)
    assert out["max_overlap_rs"] <= 1e-3
    stored = read_analysis(out_dir / "packing.h5")
    assert stored.summary["phi_mean"] == pytest.approx(out["phi_mean"], rel=1e-12)
    assert stored.summary["phi_var"] == pytest.approx(out["phi_var"], rel=1e-12)
    assert stored.summary["s_mean_rs"] == pytest.approx(out["s_mean_rs"], rel=1e-12)
    assert stored.parameters["growth"]["seed"] == 7 and stored.parameters["engine"] == "lammps"
    assert 0.6 < out["phi_mean"] < 0.8 and out["phi_var"] > 0 and out["s_mean_rs"] > 0
    assert out["wall_s"] >= out["engine_s"] > 0
    assert sorted(p.name for p in out_dir.iterdir()) == [
        "final.dump", "in.ls", "lammps.out", "log.lammps", "packing.h5", "parameters.json"]


def test_run_to_a_mean_local_fraction_with_an_engine_command(tmp_path, capsys):
    out_dir = tmp_path / "run"
    argv = ["run", "--engine", "lammps", "--n", "400", "--phi-local", "0.742", "--mu", "0.5", "--seed", "7",
            "--growth-steps", "10000", "--damping", "local", "--engine-command", "env lmp", "-o", str(out_dir), "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(JSON_KEYS) <= set(out)
    assert (out["phi_target"], out["phi_local_target"], out["damping"], out["eta"]) == (None, 0.742, "local", 0.3)
    # phi_mean is granopack's tessellation of final.dump: the target within the documented tolerance
    assert abs(out["phi_mean"] - 0.742) <= PHI_LOCAL_TOLERANCE
    packing = next(read_lammps_dump(out_dir / "final.dump"))
    assert out["phi_global"] == pytest.approx(np.pi * np.sum(packing.radii**2) / packing.box.area, rel=1e-15)
    assert read_analysis(out_dir / "packing.h5").parameters["growth"]["damping"] == "local"
    assert json.loads((out_dir / "parameters.json").read_text())["phi_local"] == 0.742
    assert "fix             cundall all python/invoke" in (out_dir / "in.ls").read_text()


def test_the_default_folder_names_the_target(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--engine", "lammps", "--n", "300", "--phi-local", "0.7", "--mu", "0.5", "--seed", "2",
                 "--growth-steps", "3000"]) == 0
    assert (tmp_path / "results" / "lammps-n300-philocal0.7-mu0.5-seed2" / "final.dump").is_file()
    assert "phi_local = 0.7" in capsys.readouterr().out


def test_run_yade_table(tmp_path, capsys):
    if not Path("/usr/bin/yade").exists():
        pytest.skip("Debian's yade is not installed")
    argv = ["run", "--engine", "yade", "--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1",
            "--growth-steps", "3000", "-o", str(tmp_path)]
    before = set(Path("/tmp").glob("yade-*"))  # YADE's own temporary folder, whatever TMPDIR says
    assert main(argv) == 0
    assert set(Path("/tmp").glob("yade-*")) <= before  # the script removes it at exit
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == ["engine", "yade"]
    assert "largest overlap / r_S" in out and "phi_var" in out
    assert (tmp_path / "packing.h5").is_file() and (tmp_path / "yade.log").is_file()


def test_default_run_folder_is_under_results(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--engine", "lammps", "--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "3",
                 "--growth-steps", "2000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert Path(out["run_dir"]) == tmp_path / "results" / "lammps-n200-phi0.742-mu0.5-seed3"
    assert [p.name for p in tmp_path.iterdir()] == ["results"]


def test_engine_failure_exits_1_with_the_log_tail(tmp_path, capsys):
    argv = ["run", "--engine", "lammps", "--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1",
            "--growth-steps", "2000", "--relax-steps", "20", "-o", str(tmp_path)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("granopack run: error: lammps: the relaxation did not reach the overlap tolerance")
    assert "--- last lines of" in err and "GRANOPACK relax steps=20" in err


def test_timeout_exits_1(tmp_path, capsys):
    argv = ["run", "--engine", "lammps", "--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1",
            "--growth-steps", "100000000", "--timeout", "1", "-o", str(tmp_path)]
    assert main(argv) == 1
    assert "lammps exceeded the timeout of 1 s" in capsys.readouterr().err


def test_missing_engine_exits_2_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    argv = ["run", "--engine", "yade", "--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1", "-o", str(tmp_path / "r")]
    assert main(argv) == 2
    assert capsys.readouterr().err == (
        "granopack run: error: 'yade' was not found on PATH; install Debian's package: apt-get install -y yade\n")


@pytest.mark.parametrize("argv, message", [
    (["--n", "200", "--phi", "0.742", "--mu", "0.5"], r"the following arguments are required: --seed"),
    (["--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1\nshell rm -rf /"], r"argument --seed: expected an integer"),
    (["--n", "200", "--phi", "0.742", "--mu", "-1", "--seed", "1"], r"granopack run: error: mu must be in \[0, 10\], got -1.0"),
    (["--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1", "--timeout", "0"], r"argument --timeout: expected > 0.0"),
    (["--n", "200", "--phi", "0.742", "--mu", "0.5", "--seed", "1", "--np", "0"], r"argument --np: expected >= 1"),
])
def test_user_mistakes_exit_2_with_one_line(argv, message, tmp_path, capsys):
    try:
        code = main(["run", "--engine", "lammps", *argv, "-o", str(tmp_path / "r")])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and __import__("re").search(message, err), err
    assert not (tmp_path / "r").exists()


def test_console_script(tmp_path):
    proc = subprocess.run(
        [str(GRANOPACK), "run", "--engine", "lammps", "--n", "300", "--phi", "0.742", "--mu", "0.5", "--seed", "2",
         "--growth-steps", "5000", "-o", str(tmp_path), "--json"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert abs(out["phi_global"] - 0.742) < 1e-6 and out["max_overlap_rs"] <= 1e-3
    bad = subprocess.run([str(GRANOPACK), "run", "--engine", "lammps", "--n", "300", "--phi", "2", "--mu", "0.5",
                          "--seed", "2", "-o", str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr == "granopack run: error: phi must be in (0, 0.9), got 2.0\n"


def test_a_second_run_into_the_same_folder_is_refused_unless_forced(tmp_path, capsys):
    argv = ["run", "--engine", "lammps", "--n", "100", "--phi", "0.7", "--mu", "0.5", "--seed", "1",
            "-o", str(tmp_path), "--json"]
    assert main(argv) == 0, capsys.readouterr().err
    capsys.readouterr()
    dump = (tmp_path / "final.dump").read_bytes()
    assert main([*argv[:10], "2", *argv[11:]]) == 2  # another seed, the same folder
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds an earlier run (final.dump, parameters.json, packing.h5" in err
    assert "give --force" in err and (tmp_path / "final.dump").read_bytes() == dump  # nothing replaced
    assert main([*argv[:10], "2", *argv[11:], "--force"]) == 0
    assert json.loads((tmp_path / "parameters.json").read_text())["seed"] == 2 and (tmp_path / "final.dump").read_bytes() != dump
