"""`--frames -5:` (a value starting with a minus sign) reaches the option, as `--frames=-5:` does."""
import json

import pytest

from granopack.cli import _signed_values, main

from test_cli_analyze import SQUARE4


@pytest.mark.parametrize("frames", ["-2:", "-1", "-3:-1"])
def test_a_negative_frame_selection_works_with_a_space(capsys, frames):
    args = ["analyze", str(SQUARE4), "--allow-overlaps", "--json"]
    assert main([*args, "--frames", frames]) == 0
    spaced = json.loads(capsys.readouterr().out)
    assert main([*args, f"--frames={frames}"]) == 0
    assert spaced == json.loads(capsys.readouterr().out)


def test_only_a_minus_and_a_digit_after_the_flag_is_joined():
    assert _signed_values(["--frames", "-5:", "x"]) == ["--frames=-5:", "x"]
    assert _signed_values(["--frames", "--json"]) == ["--frames", "--json"]  # a flag stays a flag
    assert _signed_values(["--frames", "2:", "-o", "-1"]) == ["--frames", "2:", "-o", "-1"]
    assert _signed_values(["--frames"]) == ["--frames"]
