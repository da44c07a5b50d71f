"""Every package lists exactly its public re-exports in ``__all__`` (STYLE: explicit re-exports)."""

import importlib
import re
from pathlib import Path

import pytest

PACKAGES = ["jaxctl", "jaxctl.controllers", "jaxctl.filters", "jaxctl.plants", "jaxctl.pose"]
PACKAGES += ["jaxctl.solvers"]


@pytest.mark.parametrize("name", PACKAGES)
def test_all_matches_reexports(name):
    module = importlib.import_module(name)
    source = Path(module.__file__).read_text()
    exported = set(re.findall(r"^(?:from|import) .* as (\w+)$", source, re.M))
    assert set(module.__all__) == exported
    assert all(hasattr(module, n) for n in module.__all__)
