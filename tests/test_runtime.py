"""The installed JAX runtime: what the library relies on from jaxlib itself.

jaxlib 0.10.0-0.10.2 on CPU deadlock when two batched LAPACK calls (a vmapped ``eigh`` and a
vmapped ``cholesky``, as in a vmapped QP solve) run at the same time: each hands its matrices to the
intra-op thread pool and blocks until they are done, and with as many such calls as pool threads
(two on a two-core machine) no thread is left to do them. Every thread then waits forever. jaxctl
therefore requires ``jax<0.10``; this test runs the smallest case found in a fresh process, so that a
wider pin that lets such a version back in fails here instead of hanging the suite.
"""

import subprocess
import sys
import textwrap

import jax

CONCURRENT_LAPACK = textwrap.dedent(
    """
    import jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    n, batch = 24, 64  # batch * n**3 is above jaxlib's threshold for splitting a batch over threads
    m = np.random.default_rng(0).standard_normal((batch, n, n))
    spd = m @ m.transpose(0, 2, 1) + n * np.eye(n)

    @jax.jit
    def two_batched_factorisations(a):
        def body(i, acc):
            w = jnp.linalg.eigh(a + i)[0].sum()                      # independent of the next line,
            c = jnp.linalg.cholesky(a + i * jnp.eye(n)).sum()        # so XLA may run both at once
            return acc + w + c
        return jax.lax.fori_loop(0, 20, body, 0.0)

    for k in range(5):
        float(two_batched_factorisations(spd + k))
    print("OK")
    """
)


def test_jax_is_below_the_deadlocking_releases():
    major, minor = (int(p) for p in jax.__version__.split(".")[:2])
    assert (major, minor) < (0, 10), jax.__version__


def test_concurrent_batched_lapack_calls_finish():
    res = subprocess.run(
        [sys.executable, "-c", CONCURRENT_LAPACK], capture_output=True, text=True, timeout=180
    )
    assert res.returncode == 0, res.stderr
    assert "OK" in res.stdout
