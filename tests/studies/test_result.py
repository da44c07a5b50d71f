"""The study result type (jaxctl.studies.StudyResult) and strict JSON (jaxctl._internal.report.dumps)."""

import json
import math

import numpy as np
import pytest

from jaxctl._internal.report import dumps, to_jsonable
from jaxctl.studies import Claim, StudyResult


def _result():
    claims = [
        Claim("fast", "settles within 20 ms", "31.5 ms", False),
        Claim("stable", "bounded", "yes", True),
    ]
    figures = {
        "rows": [{"reject_ms": math.inf, "sse": np.float64(0.5)}],
        "worst": np.array([1.0, np.nan, -np.inf]),
        "count": np.int64(3),
    }
    return StudyResult("toy", figures, claims, "a table", ["a.png"])


def test_claims_are_looked_up_by_name():
    r = _result()
    assert r.claim("stable").holds and not r.claim("fast").holds
    assert r.claim("fast").measured == "31.5 ms"
    with pytest.raises(KeyError, match="known: \\['fast', 'stable'\\]"):
        r.claim("no-such-claim")
    with pytest.raises(ValueError, match="unique"):
        StudyResult("dup", {}, [Claim("a", "x", "", True), Claim("a", "y", "", True)])


def test_to_json_round_trip_has_no_inf_strings():
    r = _result()
    text = r.to_json()
    assert not any(bad in text for bad in ('"inf"', '"nan"', "Infinity", "NaN"))
    data = json.loads(text)
    assert data == {
        "name": "toy",
        "rows": [{"reject_ms": None, "sse": 0.5}],
        "worst": [1.0, None, None],
        "count": 3,
        "claims": [
            {"name": "fast", "claim": "settles within 20 ms", "measured": "31.5 ms", "holds": False},
            {"name": "stable", "claim": "bounded", "measured": "yes", "holds": True},
        ],
        "plots": ["a.png"],
    }
    assert r.table == "a table" and r.figures["count"] == 3 and r.plots == ("a.png",)


def test_result_is_frozen():
    r = _result()
    with pytest.raises(AttributeError):
        r.name = "other"
    assert isinstance(r.claims, tuple) and isinstance(r.plots, tuple)


def test_dumps_writes_null_for_non_finite_numbers():
    assert json.loads(dumps({"a": float("inf"), "b": [np.nan, -np.inf, 2.0], "c": np.float32("nan")})) == {
        "a": None,
        "b": [None, None, 2.0],
        "c": None,
    }
    assert to_jsonable(np.array([[np.inf, 1]])) == [[None, 1.0]]
    assert to_jsonable({"s": "inf", "n": None, "t": True}) == {"s": "inf", "n": None, "t": True}
