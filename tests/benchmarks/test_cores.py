"""benchmarks/_cores.py: the ``--cores`` option that pins a benchmark run to one CPU core."""

import os

import _cores
import pytest


def test_default_leaves_affinity_alone():
    before = os.sched_getaffinity(0)
    assert _cores.apply_cores_option(["bench.py", "--repeats", "3"]) == "all"
    assert os.sched_getaffinity(0) == before


def test_one_core_pins_and_single_threads_blas(monkeypatch):
    before = os.sched_getaffinity(0)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(var, raising=False)
    try:
        assert _cores.apply_cores_option(["bench.py", "--cores", "1"]) == "1"
        assert os.sched_getaffinity(0) == {max(before)}
        assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
        assert _cores.describe("1") == "one pinned core"
    finally:
        os.sched_setaffinity(0, before)


def test_bad_value_and_parser():
    with pytest.raises(SystemExit, match="--cores must be one of"):
        _cores.apply_cores_option(["bench.py", "--cores", "3"])
    import argparse

    parser = argparse.ArgumentParser()
    _cores.add_cores_argument(parser)
    assert parser.parse_args(["--cores", "1"]).cores == "1"
    assert parser.parse_args([]).cores == "all"
