"""The command line as a user meets it: --help everywhere, --version, one-line errors, JSON."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import granopack
from granopack.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = sorted(next(a for a in build_parser()._actions if a.dest == "command").choices)
GRANOPACK = Path(sys.executable).with_name("granopack")


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert f"usage: granopack {command}" in capsys.readouterr().out


def test_top_level_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert all(c in out for c in COMMANDS)


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"granopack {granopack.__version__}"


def test_example_json_reports_exact_area_conservation(capsys):
    assert main(["example", "--n", "800", "--seed", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_particles"] == 800
    assert abs(out["area_sum_rel_err"]) < 1e-12
    assert abs(out["phi_global"] - 0.74) < 1e-12
    assert 0.5 < out["phi_mean"] < 0.9 and 5 < out["n_mean"] < 7


@pytest.mark.parametrize(
    "argv, message",
    [
        (["example", "--n", "0"], r"argument --n: expected >= 1, got 0"),
        (["example", "--phi", "abc"], r"argument --phi: expected a number, got 'abc'"),
        (["example", "--phi", "nan"], r"argument --phi: expected a finite number"),
        (["nonsense"], r"command 'nonsense' is not a valid option. Please choose one of example, "),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and re.search(message, err)


def test_installed_console_script_exit_code_and_single_line():
    out = subprocess.run([str(GRANOPACK), "example", "--n", "-5"], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    out = subprocess.run([str(GRANOPACK), "example", "--n", "50"], capture_output=True, text=True)
    assert out.returncode == 0 and "phi_mean" in out.stdout


def test_readme_starts_with_two_setup_commands_and_ci_runs_the_second():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", readme, re.S).group(1).strip().splitlines()
    assert len(block) == 2 and all(line.startswith("./bootstrap && ") for line in block)
    assert "pytest" in block[1]
    ci = (ROOT / ".ci" / "run").read_text()
    pattern = re.search(r"grep -m1 -E '(.*?)' README.md", ci).group(1)
    assert re.match(pattern, block[1]) and not re.match(pattern, block[0])
