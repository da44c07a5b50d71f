"""The README's ten-line example runs (with fewer scenarios) and gives a sensible number."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs(capsys):
    block = re.search(r"## Ten lines\n\n```python\n(.*?)```", README.read_text(), re.S).group(1)
    exec(compile(block.replace("10_000", "50"), "README.md", "exec"), {})
    iae = float(capsys.readouterr().out.strip().splitlines()[-1])
    assert 0.01 < iae < 1.0
