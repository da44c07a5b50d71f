"""The jaxctl command line: help, demo (small), reproduce --list, JSON output."""

import json

import pytest

from jaxctl import cli


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "demo" in out and "reproduce" in out


def test_demo_json_and_plot(tmp_path, capsys):
    assert cli.main(["demo", "--scenarios", "40", "--out", str(tmp_path), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    ctrl = figures["controllers"]
    assert set(ctrl) == {"open loop", "PID (cart 1)", "LQR (full state)"}
    # Feedback beats the drifting open loop by far; LQR with the full state beats collocated PID.
    assert ctrl["LQR (full state)"]["iae_median_m_s"] < ctrl["PID (cart 1)"]["iae_median_m_s"]
    assert ctrl["PID (cart 1)"]["iae_median_m_s"] < 0.2 * ctrl["open loop"]["iae_median_m_s"]
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def test_reproduce_list_and_unknown(capsys):
    assert cli.main(["reproduce", "--list"]) == 0
    assert cli.main(["reproduce", "no-such-study"]) == 2
    assert "unknown study" in capsys.readouterr().err
