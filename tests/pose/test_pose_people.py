import numpy as np
import pytest

from jaxctl.pose import collect_person, crowd, read_people, read_stereo, walker, write_openpose, zed2

CAM = zed2()


def _person(cam, points, conf=1.0):
    """``[u, v, c]`` of 15 world points in both images ``(15, 3)`` each."""
    from jaxctl.pose import project

    ul, ur = (np.asarray(a) for a in project(cam, points))
    c = np.full((15, 1), conf)
    return np.concatenate([ul, c], -1), np.concatenate([ur, c], -1)


def test_portions_and_ghosts_are_collected_from_openpose_files(tmp_path):
    w = walker(60, CAM, noise_px=1.0, gaps=3, swaps=1, duplications=0, seed=2)
    ul, cl, ur, cr = crowd(w, CAM, splits=3, ghosts=4, seed=5)
    write_openpose(tmp_path / "l", ul, cl)
    write_openpose(tmp_path / "r", ur, cr)
    people = read_people(tmp_path / "l")
    assert len(people) == 60 and max(len(p) for p in people) == 3
    kp = read_stereo(tmp_path / "l", tmp_path / "r", cam=CAM)
    for side, (k, uv, conf) in (
        ("left", (kp.left, w.uv_left, w.conf_left)),
        ("right", (kp.right, w.uv_right, w.conf_right)),
    ):
        np.testing.assert_array_equal(k.mask, conf > 0, err_msg=side)
        np.testing.assert_allclose(k.uv[k.mask], uv[conf > 0], atol=1e-9, err_msg=side)
    rep = kp.report
    assert rep.collected.sum() > 0 and rep.dropped.sum() >= 4 and not rep.fallback.any()
    # without Step 1 the most confident "person" is taken: the ghost, in the ghost frames
    naive = read_stereo(tmp_path / "l", tmp_path / "r")
    wrong = np.any(np.abs(np.nan_to_num(naive.left.uv) - np.nan_to_num(kp.left.uv)) > 100, axis=(1, 2))
    assert wrong.sum() >= 4


def test_collect_person_hand_case_split_and_ghost():
    truth = np.asarray(walker(30, CAM, noise_px=0.0, gaps=0, swaps=0, duplications=0).joints[10])
    left, right = _person(CAM, truth, 0.8)
    upper_l, legs_l = left.copy(), left.copy()
    upper_l[9:, 2] = 0
    legs_l[:9, 2] = 0
    ghost_l, ghost_r = _person(CAM, truth + [0.0, 0.0, 9.0], 0.99)  # consistent, but 9 m behind
    ghost_r[:, 0] += 500  # and broken: negative parallax
    al, ar, rep = collect_person(CAM, [[ghost_l, legs_l, upper_l]], [[right, ghost_r]])
    np.testing.assert_allclose(al[0], left)
    np.testing.assert_allclose(ar[0], right)
    assert int(rep.anchor_right[0]) == 0 and int(rep.collected[0]) == 6 and int(rep.dropped[0]) == 2
    # a frame with nobody in one image falls back to the most confident person of the other
    al, ar, rep = collect_person(CAM, [[left]], [[]])
    np.testing.assert_allclose(al[0], left)
    assert ar[0, :, 2].sum() == 0 and bool(rep.fallback[0])


def test_collect_person_errors():
    left, right = _person(CAM, np.tile([0.0, 0.0, 5.0], (15, 1)))
    with pytest.raises(ValueError, match="frames"):
        collect_person(CAM, [[left], [left]], [[right]])
    with pytest.raises(ValueError, match="15, 3"):
        collect_person(CAM, [[left[:10]]], [[right]])
    with pytest.raises(ValueError, match="depth_range"):
        collect_person(CAM, [[left]], [[right]], depth_range=(5.0, 1.0))


def test_write_openpose_people_axis_round_trip(tmp_path):
    uv = np.random.default_rng(0).uniform(0, 1000, (4, 2, 15, 2))
    conf = np.full((4, 2, 15), 0.7)
    conf[1, 1] = 0  # frame 1 has one person only
    write_openpose(tmp_path, uv, conf)
    people = read_people(tmp_path)
    assert [len(p) for p in people] == [2, 1, 2, 2]
    np.testing.assert_allclose(people[2][1, :, :2], uv[2, 1])
    np.testing.assert_allclose(people[2][1, :, 2], 0.7)
    with pytest.raises(ValueError, match="confidence"):
        write_openpose(tmp_path, uv, conf[:, 0])
