import json

import numpy as np
import pytest

from jaxctl.pose import read_openpose, read_stereo, write_openpose


def _uv(T=4, seed=0):
    return np.random.default_rng(seed).uniform(0, 1000, (T, 15, 2))


def test_roundtrip_with_missing(tmp_path):
    uv = _uv()
    uv[1, 3] = np.nan
    conf = np.full((4, 15), 0.8)
    write_openpose(tmp_path, uv, conf)
    kp = read_openpose(tmp_path)
    assert kp.uv.shape == (4, 15, 2)
    assert not kp.mask[1, 3] and kp.mask.sum() == 4 * 15 - 1
    assert np.isnan(kp.uv[1, 3]).all()
    np.testing.assert_allclose(kp.uv[kp.mask], uv[kp.mask])
    np.testing.assert_allclose(kp.confidence[kp.mask], 0.8)


def test_body25_layout_and_most_confident_person(tmp_path):
    a = np.zeros((25, 3))
    a[:, 0], a[:, 1], a[:, 2] = np.arange(25), 2 * np.arange(25), 0.9
    weak = a.copy()
    weak[:, 2] = 0.1
    weak[:, 0] += 1000
    doc = {
        "people": [{"pose_keypoints_2d": weak.ravel().tolist()}, {"pose_keypoints_2d": a.ravel().tolist()}]
    }
    (tmp_path / "x_000000000000_keypoints.json").write_text(json.dumps(doc))
    kp = read_openpose(tmp_path)
    np.testing.assert_allclose(kp.uv[0, :, 0], np.arange(15))  # keypoints 15-24 dropped
    np.testing.assert_allclose(kp.uv[0, :, 1], 2 * np.arange(15))
    assert read_openpose(tmp_path, person=0).uv[0, 0, 0] == 1000


def test_errors(tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "a_keypoints.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable JSON"):
        read_openpose(bad)
    short = tmp_path / "short"
    short.mkdir()
    (short / "a_keypoints.json").write_text(json.dumps({"people": [{"pose_keypoints_2d": [0.0] * 54}]}))
    with pytest.raises(ValueError, match="54 values.*BODY_25 needs 75"):
        read_openpose(short)
    uv = _uv()
    uv[:, 7] = np.nan
    write_openpose(tmp_path / "gone", uv)
    with pytest.raises(ValueError, match=r"keypoint\(s\) \[7\] are missing"):
        read_openpose(tmp_path / "gone")
    assert read_openpose(tmp_path / "gone", require_all_joints=False).mask[:, 7].sum() == 0
    with pytest.raises(ValueError, match="not a directory"):
        read_openpose(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no JSON"):
        read_openpose(tmp_path / "empty")
    with pytest.raises(ValueError, match="uv must be"):
        write_openpose(tmp_path / "w", np.zeros((3, 14, 2)))


def test_stereo_lengths(tmp_path):
    write_openpose(tmp_path / "L", _uv(4))
    write_openpose(tmp_path / "R", _uv(4, 1))
    st = read_stereo(tmp_path / "L", tmp_path / "R")
    assert st.left.uv.shape == st.right.uv.shape == (4, 15, 2)
    write_openpose(tmp_path / "R3", _uv(3, 1))
    with pytest.raises(ValueError, match="left has 4 frames but right has 3"):
        read_stereo(tmp_path / "L", tmp_path / "R3")
