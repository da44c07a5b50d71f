"""Markers of the solver tests: ``slow`` tests run only with ``JAXCTL_SLOW=1``."""


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: exhaustive test-set runs (set JAXCTL_SLOW=1)")
