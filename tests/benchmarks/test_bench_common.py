"""benchmarks/_common.py: the options, timing, output and test references the benchmark scripts share."""

import argparse
import json
import os

import _common
import pytest


def test_default_leaves_affinity_alone():
    before = os.sched_getaffinity(0)
    assert _common.apply_cores_option(["bench.py", "--repeats", "3"]) == "all"
    assert os.sched_getaffinity(0) == before


def test_one_core_pins_and_single_threads_blas(monkeypatch):
    before = os.sched_getaffinity(0)
    for var in _common.BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    try:
        assert _common.apply_cores_option(["bench.py", "--cores", "1"]) == "1"
        assert os.sched_getaffinity(0) == {max(before)}
        assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
        assert _common.describe("1") == "one pinned core"
        assert _common.describe("1", keep_memory=True) == "one pinned core, freed memory kept (glibc malloc)"
    finally:
        os.sched_setaffinity(0, before)


def test_bad_value_and_parser():
    with pytest.raises(SystemExit, match="--cores must be one of"):
        _common.apply_cores_option(["bench.py", "--cores", "3"])
    parser = argparse.ArgumentParser()
    _common.add_cores_argument(parser)
    assert parser.parse_args(["--cores", "1"]).cores == "1"
    assert parser.parse_args([]).cores == "all"


def test_early_option_reads_argv_before_argparse():
    argv = ["bench.py", "--cpu-devices", "2", "--vector-width=256"]
    assert _common.early_option("--cpu-devices", "", argv) == "2"
    assert _common.early_option("--vector-width", "512", argv) == "256"
    assert _common.early_option("--cores", "all", argv) == "all"
    assert _common.early_option("--cores", "all", ["bench.py", "--cores"]) == "all"  # no value: argparse says


def test_benchmark_parser_shared_options():
    p = _common.benchmark_parser("Benchmark: title line.\n\nMore.", cores=True, keep_memory=True)
    p.add_argument("--n", type=int, default=4)
    args = p.parse_args(["--json", "--cores", "1", "--keep-memory", "--repeats", "5"])
    assert (args.json, args.cores, args.keep_memory, args.repeats, args.n) == (True, "1", True, 5, 4)
    assert p.description == "Benchmark: title line."
    args = _common.benchmark_parser("x", repeats=None).parse_args([])
    assert not hasattr(args, "repeats") and not hasattr(args, "cores") and args.json is False
    assert not _common.apply_keep_memory(["bench.py"])


def test_timing_is_the_report_median_time():
    from jaxctl._internal import report

    assert _common.median_time is report.median_time  # one implementation
    assert _common.dumps is report.dumps and _common.format_table is report.format_table
    calls = []
    times = _common.interleaved_medians({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, 3)
    assert calls == ["a", "b"] * 3  # in turn, round after round
    assert set(times) == {"a", "b"} and all(t >= 0 for t in times.values())
    with pytest.raises(AttributeError):
        _common.no_such_name  # noqa: B018


def test_print_result_and_progress(capsys):
    rows = [["jaxctl", 1.5, 2]]
    from jaxctl._internal.report import to_jsonable

    figures = {"s": 1.5, "nan": float("nan")}
    assert _common.print_result(True, figures, ["tool", "s", "n"], rows) == 0
    assert json.loads(capsys.readouterr().out) == to_jsonable(figures)  # report.dumps
    _common.print_result(False, {}, ["tool", "s", "n"], rows, "Title")
    _common.progress("working ...")
    _common.progress("hidden", quiet=True)
    out = capsys.readouterr()
    assert out.out.splitlines()[0] == "Title" and "jaxctl" in out.out
    assert out.err == "working ...\n"
