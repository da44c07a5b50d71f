import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl.pose import (
    ARM_PAIR,
    LEG_PAIR,
    correct_swaps,
    detect_swaps,
    interpolate_missing,
    vertical_average,
    walker,
)


def test_eq4_hand_case_and_numpy_reference():
    s = np.array([0, 0, 2.0, 0, 0, 8.0, 0, 0])
    mask = s != 0
    out = np.asarray(interpolate_missing(s[:, None, None], mask[:, None]))[:, 0, 0]
    # eq. 4 inside, held values at both ends
    np.testing.assert_allclose(out, [2, 2, 2, 4, 6, 8, 8, 8])
    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 15, 2))
    m = rng.random((30, 15)) > 0.3
    m[0], m[-1] = True, True
    got = np.asarray(interpolate_missing(np.where(m[..., None], x, np.nan), m))
    t = np.arange(30)
    for j in range(15):
        for d in range(2):
            np.testing.assert_allclose(got[:, j, d], np.interp(t, t[m[:, j]], x[m[:, j], j, d]))


def test_eq4_errors():
    m = np.ones((5, 15), bool)
    m[:, 4] = False
    with pytest.raises(ValueError, match=r"joint\(s\) \[4\] are never observed"):
        interpolate_missing(np.zeros((5, 15, 2)), m)
    with pytest.raises(ValueError, match="bool mask"):
        interpolate_missing(np.zeros((5, 15, 2)), np.ones((5, 14), bool))


def _clean(frames=90):
    return walker(frames, noise_px=0.0, gaps=0, swaps=0, duplications=0).clean_left


def test_swap_detected_and_undone():
    clean = _clean()
    uv = clean.copy()
    r, lft = list(LEG_PAIR[0]), list(LEG_PAIR[1])
    sR = clean[:, 11, 0] - clean[:, 14, 0]
    t0 = int(np.argmax(np.abs(sR[10:70]))) + 10  # legs far apart: a visible swap
    uv[t0 : t0 + 3, r + lft] = clean[t0 : t0 + 3, lft + r]
    rep = detect_swaps(uv)
    assert rep.swaps.tolist() == [t0, t0 + 3]
    fixed, mask, _ = correct_swaps(uv, np.ones((90, 15), bool))
    np.testing.assert_allclose(fixed, clean)
    assert mask.all()


def test_duplication_masked_and_interpolated():
    clean = _clean()
    uv = clean.copy()
    sR = clean[:, 11, 0] - clean[:, 14, 0]
    t0 = int(np.argmax(np.abs(sR[10:70]))) + 10
    uv[t0 : t0 + 2, list(LEG_PAIR[1])] = clean[t0 : t0 + 2, list(LEG_PAIR[0])]  # left leg on the right
    rep = detect_swaps(uv)
    assert rep.dup_left.tolist() == [t0, t0 + 2] and rep.swaps.size == 0
    fixed, mask, _ = correct_swaps(uv, np.ones((90, 15), bool))
    assert not mask[t0 : t0 + 2, list(LEG_PAIR[1])].any() and mask.sum() == 90 * 15 - 6
    filled = np.asarray(interpolate_missing(fixed, mask))
    assert np.abs(filled - clean).max() < 3.0  # pixels: a 2-frame linear bridge


def test_clean_walk_has_no_events_and_arms_work():
    clean = _clean()
    for pair in (LEG_PAIR, ARM_PAIR):
        rep = detect_swaps(clean, pair)
        assert rep.swaps.size == rep.dup_left.size == rep.dup_right.size == 0
    with pytest.raises(ValueError, match="interpolate"):
        detect_swaps(np.full((10, 15, 2), np.nan))


def test_vertical_average():
    left = jnp.array([[10.0, 100.0], [20.0, 200.0]])
    right = jnp.array([[5.0, 102.0], [15.0, 198.0]])
    a, b = vertical_average(left, right)
    np.testing.assert_allclose(a, [[10.0, 101.0], [20.0, 199.0]])
    np.testing.assert_allclose(b, [[5.0, 101.0], [15.0, 199.0]])
    with pytest.raises(ValueError):
        vertical_average(left, right[:1])
