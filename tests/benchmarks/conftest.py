"""Tests of the benchmark scripts at tiny sizes: ``benchmarks/`` is put on ``sys.path`` for their imports."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
