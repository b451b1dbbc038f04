"""The report's two targets on hand-made learning curves: speed alone, and the gait at the speed."""

from leglab.app.outputs.report_plan import ReportPlan, plan_runs
from leglab.app.outputs.targets import compare, meets_gait, steps_to_target, why_not_faster


def point(steps: int, vx: float, cm: float, surv: float = 1.0) -> dict:
    return {"env_steps": steps, "vx_error": vx, "contact_match": cm, "survival": surv}


def test_the_gait_target_needs_speed_and_gait_and_survival():
    fast_wrong_feet = [point(100, 0.3, 0.2), point(200, 0.05, 0.3), point(300, 0.04, 0.4)]
    right_feet_slow = [point(100, 0.4, 0.85), point(200, 0.3, 0.9), point(300, 0.2, 0.9)]
    both_late = [point(100, 0.3, 0.5), point(200, 0.08, 0.7), point(300, 0.06, 0.82)]
    falls = [point(100, 0.05, 0.9, surv=0.5)]
    assert steps_to_target(fast_wrong_feet) == 200
    assert steps_to_target(fast_wrong_feet, meets_gait) is None
    assert steps_to_target(right_feet_slow) is None
    assert steps_to_target(right_feet_slow, meets_gait) is None
    assert steps_to_target(both_late) == 200
    assert steps_to_target(both_late, meets_gait) == 300
    assert steps_to_target(falls) == 100 and not meets_gait(falls[0])
    assert not meets_gait(point(100, None, 0.9) | {"vx_error": None})


def test_a_baseline_that_never_reaches_the_gait_target_makes_the_ratio_a_lower_bound():
    plan = ReportPlan(
        3, 10, 100, 2, ("trot",), ("inl", "mimic", "bc_curriculum"), 4, 1.0, 4, 1.0, iml_factor=10
    )
    budget_iml = plan.iterations_of("mimic") * 24 * 100
    per_seed = {
        "inl": {"trot": [4800, 7200, 7200]},
        "mimic": {"trot": [None, None, None]},
        "bc_curriculum": {"trot": [48000, None, 24000]},
    }
    c = compare(per_seed, plan.budget_of)
    assert c["best_iml"] == "bc_curriculum"
    assert c["best_iml_steps"] == (48000 + budget_iml + 24000) / 3
    assert c["ratio_is_lower_bound"] and c["ratio"] == round(c["best_iml_steps"] / 6400, 2)
    assert c["met"] == (c["ratio"] >= 3)
    # INL itself missing it in a seed gives no ratio, and the report says why in words
    c = compare({"inl": {"trot": [4800, None, 7200]}, "mimic": {"trot": [None] * 3}}, plan.budget_of)
    assert c["ratio"] is None and "INL did not reach" in c["note"]
    why = why_not_faster(c, {"inl": [point(7200, 0.05, 0.7)], "mimic": [point(72000, 0.3, 0.1)]})
    assert why.startswith("INL did not reach") and "mimic: at 0.07 M steps vx error 0.3" in why


def test_fewer_iml_seeds_plan_fewer_baseline_runs_of_the_longer_budget():
    plan = ReportPlan.make(False, 3, 100, None, ("trot",), ("inl", "mimic", "bc_curriculum"), 8, iml_seeds=1)
    names = [s.name for s in plan_runs(plan)]
    assert names == [
        "inl_trot_s0",
        "inl_trot_s1",
        "inl_trot_s2",
        "mimic_trot_s0_x8",
        "bc_curriculum_trot_s0_x8",
    ]
    assert plan.iterations_of("mimic") == 800 and plan.iterations_of("inl") == 100
