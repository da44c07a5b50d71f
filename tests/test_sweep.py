"""sweep and grid: equal to vmap / loops, chunking, PRNG batches, sharding over two CPU devices."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TraceCounter

import jaxctl


def closed_loop_iae(p):
    plant = jaxctl.state_space([[0.0, 1.0], [-1.0, -0.2]], [[0.0], [1.0]], E=[[0.0], [1.0]])
    dist = jaxctl.signals.smooth_random(p["key"], 1, 0.5, 2.0)
    ctrl = jaxctl.state_feedback(jnp.stack([p["kp"], jnp.asarray(1.0)])[None, :])
    traj = jaxctl.simulate(plant, ctrl, jnp.zeros(2), disturbance=dist, dt=0.05, steps=100)
    return {"iae": jaxctl.metrics.iae(traj.x[:, 0], 0.05), "xf": traj.x_final}


def test_grid_order_and_lengths():
    g = jaxctl.grid(a=[1, 2, 3], b=np.array([[0.0, 1.0], [2.0, 3.0]]))
    assert g["a"].tolist() == [1, 1, 2, 2, 3, 3]
    assert g["b"].shape == (6, 2) and g["b"][1].tolist() == [2.0, 3.0]
    keys = jax.random.split(jax.random.key(0), 4)
    gk = jaxctl.grid(k=keys, c=[0.0, 1.0])
    assert gk["k"].shape == (8,)
    np.testing.assert_array_equal(jax.random.key_data(gk["k"][2]), jax.random.key_data(keys[1]))
    with pytest.raises(ValueError, match="non-empty"):
        jaxctl.grid(a=[])


def test_sweep_equals_vmap_and_loop_with_chunks(capsys):
    batch = jaxctl.grid(kp=jnp.array([0.5, 2.0, 8.0]), key=jax.random.split(jax.random.key(1), 5))
    direct = jax.vmap(closed_loop_iae)(batch)
    out = jaxctl.sweep(closed_loop_iae, batch, chunk_size=4, progress=True, label="test")
    for name in ("iae", "xf"):
        np.testing.assert_allclose(out[name], direct[name], rtol=1e-12)
    assert "test 100%" in capsys.readouterr().err
    looped = [closed_loop_iae(jax.tree.map(lambda a, i=i: a[i], batch))["iae"] for i in range(15)]
    np.testing.assert_allclose(out["iae"], looped, rtol=1e-12)
    # Stiffer gain, less position error, on every scenario.
    iae = out["iae"].reshape(3, 5)
    assert np.all(iae[2] < iae[0])


def test_repeated_sweeps_reuse_the_compiled_program():
    counted = TraceCounter(lambda p: jnp.sum(p**2))
    first = jaxctl.sweep(counted, np.arange(6.0).reshape(3, 2), progress=False)
    second = jaxctl.sweep(counted, np.ones((3, 2)), progress=False)
    np.testing.assert_allclose(first, [1.0, 13.0, 41.0])
    np.testing.assert_allclose(second, [2.0, 2.0, 2.0])
    assert counted.count == 1


def test_sweep_bad_batches():
    with pytest.raises(ValueError, match="same leading"):
        jaxctl.sweep(lambda p: p, {"a": np.zeros(3), "b": np.zeros(4)}, progress=False)
    with pytest.raises(ValueError, match="chunk_size"):
        jaxctl.sweep(lambda p: p, np.zeros(3), chunk_size=0, progress=False)


SHARDED = textwrap.dedent(
    """
    import jax, jax.numpy as jnp, numpy as np
    jax.config.update("jax_enable_x64", True)
    import jaxctl
    assert len(jax.devices()) == 2, jax.devices()
    def f(p):
        return jnp.sin(p["a"]) * p["b"] + jax.random.normal(p["k"])
    batch = jaxctl.grid(a=np.linspace(0, 1, 7), b=np.arange(3.0),
                        k=jax.random.split(jax.random.key(0), 2))
    sharded = jaxctl.sweep(f, batch, chunk_size=5, progress=False)
    single = jaxctl.sweep(f, batch, devices=jax.devices()[:1], progress=False)
    np.testing.assert_allclose(sharded, single, rtol=1e-14)
    np.testing.assert_allclose(sharded, jax.vmap(f)(batch), rtol=1e-14)
    print("OK", sharded.shape)
    """
)


def test_sharded_over_two_devices_equals_unsharded():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    res = subprocess.run(
        [sys.executable, "-c", SHARDED], env=env, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr
    assert "OK (42,)" in res.stdout
