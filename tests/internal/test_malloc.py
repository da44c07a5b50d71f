"""keep_freed_memory: repeated XLA:CPU calls stop page-faulting (measured in fresh processes)."""

import json
import subprocess
import sys
import textwrap

import pytest

import jaxctl

_PROBE = textwrap.dedent(
    """
    import json, resource, sys
    import jaxctl, jax, jax.numpy as jnp
    applied = jaxctl.keep_freed_memory() if sys.argv[1] == "keep" else None
    f = jax.jit(lambda x: jnp.cumsum(jnp.sin(x)) @ jnp.cumsum(jnp.cos(x)))  # 32 MiB of temporaries
    x = jnp.linspace(0.0, 1.0, 4 << 20)
    for _ in range(3):
        f(x).block_until_ready()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(10):
        f(x).block_until_ready()
    faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 10
    print(json.dumps(dict(applied=applied, faults=faults)))
    """
)


def _probe(mode):
    out = subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # 53 s; make test-slow
def test_keep_freed_memory_removes_page_faults_of_repeated_calls():
    kept = _probe("keep")
    if not kept["applied"]:
        pytest.skip("the C library is not glibc")
    plain = _probe("plain")
    # each call touches 32 MiB of fresh pages (~12,000 faults) by default; with memory kept, ~3 on
    # an idle machine, 800-2,500 beside another busy process (some buffers then come from other
    # threads' arenas): a factor of 5 or more
    assert plain["faults"] > 2000
    assert kept["faults"] < 0.5 * plain["faults"]


@pytest.mark.parametrize("bad", [-1, 2**31, 1.5])
def test_keep_freed_memory_rejects_bad_pad(bad):
    with pytest.raises(ValueError, match="top_pad_bytes"):
        jaxctl.keep_freed_memory(bad)
