import json

import pytest

from leglab.app.cli import main
from leglab.app.outputs.report_plan import AMPLITUDES, PERIODS, TEST_TERRAINS

pytestmark = pytest.mark.slow


@pytest.mark.long
def test_quick_report_writes_every_file_with_the_documented_keys_and_resumes(tmp_path, capsys):
    out, runs = tmp_path / "gaits", tmp_path / "runs"
    args = ["report", "gaits", "--quick", "--iterations", "2", "--num-envs", "16"]
    args += ["--gaits", "trot", "pace", "--gait-factor", "2", "--out", str(out), "--runs", str(runs)]
    assert main(args) == 0
    for f in ("README.md", "summary.json", "learning_curves.png", "adaption.png", "terrains.png"):
        assert (out / f).stat().st_size > 500, f
    s = json.loads((out / "summary.json").read_text())
    assert set(s["steps_to_target"]) == {"inl", "mimic", "bc_curriculum", "inl_fixed_start"}
    assert set(s["steps_to_target"]["inl"]) == {"trot", "pace"}
    assert "trot" in s["steps_to_target"]["mimic"] and "trot" in s["steps_to_target"]["bc_curriculum"]
    assert {"ratio", "target_ratio"} <= set(s["inl_vs_iml"]) or "note" in s["inl_vs_iml"]
    # the gait target beside the speed one, in the same shape
    assert {m: set(g) for m, g in s["steps_to_gait_target"].items()} == {
        m: set(g) for m, g in s["steps_to_target"].items()
    }
    assert {"ratio", "target_ratio"} <= set(s["inl_vs_iml_gait"]) or "note" in s["inl_vs_iml_gait"]
    assert s["gait_target"] == {"vx_error": 0.1, "contact_match": 0.8, "survival": 0.95}
    assert s["limit_sps"] > 100  # wall times are read beside the machine's speed
    cols = {f"period×{f}" for f in PERIODS} | {f"amplitude×{f}" for f in AMPLITUDES}
    assert set(s["adaption"]) == {"trot", "pace"}
    for row in s["adaption"].values():
        assert set(row) == cols
        assert all({"survival", "contact_match", "vx_error"} <= set(v) for v in row.values())
    assert set(s["terrain"]) == {
        "inl_trot_s0",
        "mimic_trot_s0",
        "bc_curriculum_trot_s0",
        "inl_fixed_start_trot_s0",
        "inl_pace_s0_x2",
    }
    # the gaits other than trot train gait-factor times as long, under a name that says so
    assert json.loads((runs / "inl_pace_s0_x2" / "done.json").read_text())["iterations"] == 4
    assert json.loads((runs / "inl_trot_s0" / "done.json").read_text())["iterations"] == 2
    for row in s["terrain"].values():
        assert set(row) == set(TEST_TERRAINS)
        assert all(isinstance(v["reward_per_step"], float) for v in row.values())
    assert all(s["terrains"][t]["roughness_cm"] >= 0 for t in TEST_TERRAINS)
    # one gait-conditioned policy, judged at each gait of the set
    assert set(s["gait_conditioned"]) == {"trot", "pace"}
    assert all({"survival", "contact_match", "vx_error"} <= set(v) for v in s["gait_conditioned"].values())
    assert 0.0 <= s["switch_survival"] <= 1.0  # the same policy, its gait changed every 2 s (issue 18)
    assert isinstance(s["switch_falls"], dict)  # which changes its falls came in
    cond = json.loads((runs / "inl_gaits_s0" / "config.json").read_text())["env"]["commands"]
    assert cond["gaits"] == ["trot", "pace"]
    # its changes within episodes start where the defaults put them in a 20 M run (8 M, 17 M), scaled
    budget = 2 * 24 * 16
    assert (cond["changes_from_steps"], cond["gait_changes_from_steps"]) == (
        round(0.4 * budget),
        round(0.85 * budget),
    )
    readme = (out / "README.md").read_text()
    assert "## INL vs IML on the gait target" in readme
    assert "![learning curves](learning_curves.png)" in readme and "leglab report gaits --quick" in readme

    # a second run (an interrupted one, resumed) never retrains a finished run
    stamps = {p: p.stat().st_mtime_ns for p in runs.rglob("model_*.pt")}
    capsys.readouterr()
    assert main(args) == 0
    assert "finished earlier, kept" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in runs.rglob("model_*.pt")} == stamps


def test_an_unfinished_run_resumes_from_its_checkpoint(tmp_path):
    out, runs = tmp_path / "gaits", tmp_path / "runs"
    base = ["report", "gaits", "--quick", "--num-envs", "16", "--gaits", "trot", "--methods", "inl"]
    base += ["--out", str(out), "--runs", str(runs)]
    assert main([*base, "--iterations", "2"]) == 0
    run = runs / "inl_trot_s0"
    (run / "done.json").unlink()  # as if it had been killed after its last checkpoint
    assert main([*base, "--iterations", "4"]) == 0
    rows = (run / "progress.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows][-2:] == [2, 3]
    assert json.loads((run / "done.json").read_text())["iterations"] == 4
