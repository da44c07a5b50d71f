import json
from pathlib import Path

from jaxctl.studies import StudyResult, pose


def test_study_runs_end_to_end_small(tmp_path):
    cfg = {
        "puppet-I, no filters": {"model": "puppet1", "lrf_rank": None, "lrf3d_rank": None, "sarf_rank": None}
    }
    res = pose.run(frames=30, out=tmp_path, progress=False, configs=cfg)
    assert isinstance(res, StudyResult) and res.name == "pose" and res.claims == ()
    fig = res.figures
    stages = fig["configs"]["puppet-I, no filters"]["stages"]
    assert stages["puppet"]["mpjpe_m"] < stages["completed"]["mpjpe_m"]
    assert "MPJPE m" in res.table and "puppet-I, no filters" in res.table
    rows = {(r["input"], r["iterations"]): r for r in fig["sarf_check"]}
    assert rows[("ground truth", 1)]["moved_m"] < rows[("ground truth", 100)]["moved_m"]
    assert Path(fig["plot"]).is_file() and res.plots == (fig["plot"],)
    assert len(list((tmp_path / "pose_json" / "left").glob("*_keypoints.json"))) == 30
    s1 = fig["step1"]  # Step 1 undid the portions and ghosts written into the files
    assert s1["recovered"] and s1["portion_keypoints"] > 0 and s1["ghosts_dropped"] > 0
    data = json.loads(res.to_json())  # the JSON keeps the figures' keys at the top level
    assert data["configs"].keys() == fig["configs"].keys() and data["plot"] == fig["plot"]
