"""The jaxctl command line: help, argument errors, demo (small), reproduce --list, JSON and progress."""

import json
import math
import sys

import pytest

from jaxctl import cli
from jaxctl.studies import STUDIES, Claim, StudyResult


def test_help(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "demo" in out and "reproduce" in out


def _argument_error(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    return captured.err


@pytest.mark.parametrize("value", ["-5", "0", "1.5", "many"])
def test_scenarios_must_be_a_positive_int(value, capsys):
    err = _argument_error(["demo", "--scenarios", value], capsys)
    assert "--scenarios" in err and "positive integer" in err


@pytest.mark.parametrize("command", ["demo", "reproduce"])
def test_out_must_be_a_folder(command, tmp_path, capsys):
    file = tmp_path / "a-file"
    file.write_text("x")
    for out in (file, file / "sub", ""):
        err = _argument_error([command, "--out", str(out) if out else ""], capsys)
        assert "--out" in err


def test_reproduce_list_and_unknown(capsys):
    assert cli.main(["reproduce", "--list"]) == 0
    listing = capsys.readouterr().out
    assert all(name in listing for name in ("mrmrac", "pose", "pso-lqr"))
    err = _argument_error(["reproduce", "no-such-study"], capsys)
    assert "unknown study 'no-such-study'" in err and "--list" in err


def test_demo_json_and_plot(tmp_path, capsys):
    assert cli.main(["demo", "--scenarios", "40", "--out", str(tmp_path), "--json"]) == 0
    captured = capsys.readouterr()
    figures = json.loads(captured.out)  # stdout is the JSON object alone
    assert "(run)" in captured.err  # the sweep's progress bars went to stderr
    ctrl = figures["controllers"]
    assert set(ctrl) == {"open loop", "PID (cart 1)", "LQR (full state)"}
    for c in ctrl.values():  # compilation and the compiled run timed apart
        assert c["compile_s"] >= 0 and c["run_s"] > 0 and c["seconds"] >= c["run_s"]
    # Feedback beats the drifting open loop by far; LQR with the full state beats collocated PID.
    assert ctrl["LQR (full state)"]["iae_median_m_s"] < ctrl["PID (cart 1)"]["iae_median_m_s"]
    assert ctrl["PID (cart 1)"]["iae_median_m_s"] < 0.2 * ctrl["open loop"]["iae_median_m_s"]
    assert figures["plot"] == figures["plots"][0] and figures["name"] == "demo"
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def _fake_study(out, progress):
    """A study in no time: prints on stdout (the CLI must move it to stderr), non-finite figures."""
    print("a stray print of the study")
    if progress:
        print("[fake] stage 1 of 1", file=sys.stderr)
    claims = [Claim("bounded", "the error stays bounded", "inf", False)]
    figures = {"error": math.inf, "rows": [{"x": math.nan, "y": 1.0}], "seconds": 0.0}
    return StudyResult("fake", figures, claims, "fake table", [])


@pytest.fixture
def fake_study(monkeypatch):
    monkeypatch.setitem(STUDIES, "fake", ("a fake study for the CLI tests", f"{__name__}:_fake_study"))


def test_reproduce_json_is_pure_with_progress_on_stderr(fake_study, tmp_path, capsys):
    assert cli.main(["reproduce", "fake", "--json", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    figures = json.loads(captured.out)
    assert figures["error"] is None and figures["rows"] == [{"x": None, "y": 1.0}]
    assert figures["claims"] == [
        {"name": "bounded", "claim": "the error stays bounded", "measured": "inf", "holds": False}
    ]
    assert "Infinity" not in captured.out and "NaN" not in captured.out
    assert "[fake] stage 1 of 1" in captured.err and "a stray print" in captured.err
    assert "[jaxctl] reproduce fake: started" in captured.err


def test_reproduce_quiet_and_table(fake_study, tmp_path, capsys):
    assert cli.main(["reproduce", "fake", "--quiet", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == "fake table"
    assert "[fake]" not in captured.err and "[jaxctl]" not in captured.err
