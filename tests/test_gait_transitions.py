"""Gait changes move each leg to the new gait's offsets over about a cycle, in training and on the page."""

import numpy as np
import pytest
import torch

from leglab.core import gaits
from leglab.core.config import CONDITIONED_STRIDES, ActionCfg, EnvCfg
from leglab.core.env import VelocityEnv

NAMES = gaits.GAIT_NAMES


def _largest_steps(
    a: str,
    b: str,
    cycles: float,
    per_step: float = 0.04,
    n: int = 256,
    align: bool = False,
    start_phase: float | None = None,
):
    """The largest per-step change of any leg's lift (as a fraction of the amplitude) while walking `a`,
    across the change to `b`, and while walking `b`."""
    offsets, duty = gaits.gait_tables(NAMES)
    clock = np.random.default_rng(0).random(n).astype(np.float32)
    gait = np.full(n, NAMES.index(a))
    blend = gaits.GaitBlend(offsets, duty, gait, cycles, align=align, start_phase=start_phase)
    lifts = []
    for t in range(200):
        if t == 75:
            gait = np.full(n, NAMES.index(b))
        blend.update(gait, clock)
        lifts.append(
            gaits.swing_lift(gaits.leg_phases(clock, blend.offsets), blend.duty) * blend.gain[:, None]
        )
        clock = np.mod(clock + per_step, 1.0)
        blend.advance(np.full(n, per_step, np.float32))
    d = np.abs(np.diff(np.array(lifts), axis=0)).max(axis=(1, 2))
    return d[:70].max(), d[74:130].max(), d[140:].max()


@pytest.mark.parametrize(("align", "start_phase"), [(False, None), (True, None), (True, 0.0)])
@pytest.mark.parametrize("a", NAMES)
def test_no_leg_jumps_across_any_gait_change(a, align, start_phase):
    for b in NAMES:
        if b == a:
            continue
        cycles = ActionCfg().gait_change_cycles
        before, across, after = _largest_steps(a, b, cycles, align=align, start_phase=start_phase)
        # one cycle: 1.13 × at worst (step → pace); half a cycle (`gait_change_cycles` 0.5): 1.25 ×
        assert across <= 1.2 * max(before, after), (a, b, before, across, after)
        # the same change made at once would jump a leg from stance to full lift
        _, abrupt, _ = _largest_steps(a, b, cycles=1e-6)
        assert abrupt > 1.4 * max(before, after), (a, b, abrupt)


def test_a_gait_s_own_feedforward_lead_moves_with_the_blend_not_at_once():
    offsets, duty = gaits.gait_tables(NAMES)
    lead = np.array([ActionCfg().lead_for(g) for g in NAMES], np.float32)
    trot, step = NAMES.index("trot"), NAMES.index("step")
    assert lead[step] < lead[trot]
    per_step, cycles = 0.04, 0.5
    blend = gaits.GaitBlend(offsets, duty, np.array([trot]), cycles, lead)
    seen = []
    for t in range(40):
        blend.update(np.array([step if t >= 5 else trot]))
        seen.append(float(blend.lead[0]))
        blend.advance(np.array([per_step], np.float32))
    assert seen[0] == pytest.approx(lead[trot]) and seen[-1] == pytest.approx(lead[step])
    # a smoothstep rises at most 1.5 × its mean rate
    bound = 1.5 * abs(lead[step] - lead[trot]) * per_step / cycles
    assert np.abs(np.diff(seen)).max() <= bound + 1e-7


@pytest.mark.parametrize(
    ("leads", "message"),
    [
        ({"gallop": 0.1}, "gait_phase_leads names an unknown gait 'gallop'; valid gaits: "),
        ({"step": 1.0}, r"\[0, 1\)"),
    ],
)
def test_a_gait_lead_for_no_gait_or_out_of_range_is_a_one_line_error(leads, message):
    cfg = EnvCfg(num_envs=2)
    cfg.action.gait_phase_leads = leads
    with pytest.raises(ValueError, match=message):
        cfg.validate()


@pytest.mark.parametrize("new", ["pace", "step"])  # step leads by less (ActionCfg.gait_phase_leads)
def test_the_env_blends_a_page_s_gait_change_and_arrives_at_the_new_gait(new):
    n = 32  # clocks drawn at random: some legs are mid-swing at the change
    env = VelocityEnv(EnvCfg(num_envs=n, gait="trot"))
    env.command.hold({"vx": 0.0}, "trot")
    env.reset_now(np.arange(n))
    zero = torch.zeros(n, env.num_actions)
    steps = []
    for t in range(150):
        if t == 50:
            env.command.apply(np.arange(n), "gait", new)  # what the page's dropdown does
        prev = env.a_ff.copy()
        env.step(zero)
        kept = ~env.terminated  # a world that fell restarts on its gait at once: not a transition
        steps.append(np.abs(env.a_ff - prev)[kept].max(initial=0.0))
    assert max(steps[50:80]) <= 1.2 * max(steps[:50])
    g = NAMES.index(new)
    # the new gait's offsets, all shifted by the one amount the aligned change chose (a gait is their differences)
    shift = env.blend.shift[:, None]
    # trot → pace moves each leg a quarter cycle, not two legs half a cycle; trot → step each an eighth
    assert np.median(np.abs(shift)) == pytest.approx({"pace": 0.25, "step": 0.125}[new])
    arrived = np.mod(env.blend.offsets - env.gait_offsets[g] - shift + 0.5, 1.0) - 0.5
    assert np.abs(arrived).max() < 1e-5
    assert np.allclose(env.blend.lead, env.cfg.action.lead_for(new))
    want = gaits.leg_phases(env.clock, np.mod(env.gait_offsets[[g] * n] + shift, 1.0)) < env.gait_duty[g]
    assert np.array_equal(env.desired_contacts, want)


def test_a_reset_takes_its_gait_at_once_and_training_changes_gaits_within_episodes():
    cfg = EnvCfg(num_envs=64, gait="trot", episode_s=60.0)
    cfg.commands.gaits = ("trot", "pace", "bound")
    cfg.commands.gait_change_s = (0.5, 1.0)
    env = VelocityEnv(cfg)
    assert np.allclose(env.blend.offsets, env.gait_offsets[env.command.gait_idx])  # drawn at reset, no blend
    first = env.command.gait_idx.copy()
    zero = torch.zeros(64, env.num_actions)
    changed_mid_blend = 0
    for _ in range(60):  # 1.2 s: every world has drawn again at least once
        env.step(zero)
        changed_mid_blend += int((env.blend.progress < 1.0).sum())
    assert (env.command.gait_idx != first).any()
    assert changed_mid_blend > 0  # the draws within an episode blend
    assert np.all(np.isinf(env.command.gait_timer) | (env.command.gait_timer <= 1.0))


@pytest.mark.parametrize("share", [0.0, 0.25])
def test_only_the_share_of_episodes_drawn_to_change_gaits_changes_them(share):
    cfg = EnvCfg(num_envs=400, gait="trot", episode_s=60.0)
    cfg.commands.gaits = ("trot", "pace", "bound")
    cfg.commands.gait_change_s = (0.2, 0.4)
    cfg.commands.gait_change_share = share
    env = VelocityEnv(cfg)
    first = env.command.gait_idx.copy()
    zero = torch.zeros(400, env.num_actions)
    ever, fell = np.zeros(400, bool), np.zeros(400, bool)
    for _ in range(30):  # 0.6 s: each world drawn to change has drawn a new gait at least once
        env.step(zero)
        ever |= env.command.gait_idx != first
        fell |= env.terminated  # a world that fell drew a fresh episode, gait and all
    ever &= ~fell
    # a world drawn to change redraws 1-3 times here, each redraw another gait two times in three
    assert share / 2 < ever.mean() <= share + 0.06 if share else not ever.any(), ever.mean()
    keeps = np.isinf(env.command.gait_timer)
    assert abs(keeps.mean() - (1 - share)) < 0.08 if share else keeps.all()


def test_the_draw_odds_set_how_often_each_gait_is_drawn():
    cfg = EnvCfg(num_envs=3000, gait="trot")
    cfg.commands.gaits = ("step", "trot", "pace")
    cfg.commands.gait_draw_weights = {"step": 3.0}  # pace and trot weigh 1: step 3 in 5
    env = VelocityEnv(cfg)
    drawn = np.bincount(env.command.gait_idx, minlength=len(env.gait_names))
    share = {g: drawn[env.gait_names.index(g)] / 3000 for g in cfg.commands.gaits}
    assert abs(share["step"] - 0.6) < 0.04 and abs(share["trot"] - 0.2) < 0.03, share
    cfg.commands.gait_draw_weights = {}
    even = np.bincount(VelocityEnv(cfg).command.gait_idx) / 3000
    assert np.all(np.abs(even[even > 0] - 1 / 3) < 0.04), even


@pytest.mark.parametrize("odds", [{"bound": 2.0}, {"step": 0.0}, {"step": float("nan")}])
def test_draw_odds_for_a_gait_not_drawn_or_not_positive_are_a_one_line_error(odds):
    cfg = EnvCfg(num_envs=2)
    cfg.commands.gaits = ("step", "trot")
    cfg.commands.gait_draw_weights = odds
    with pytest.raises(ValueError, match="gait_draw_weights must give positive, finite odds"):
        cfg.validate()


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("gait_change_cycles", 0.0, "gait_change_cycles must be positive"),
        ("gait_change_share", 1.5, r"gait_change_share must be in \[0, 1\]"),
        ("gait_change_share", float("nan"), r"gait_change_share must be in \[0, 1\]"),
    ],
)
def test_a_gait_change_setting_out_of_range_is_a_one_line_error(field, value, message):
    cfg = EnvCfg(num_envs=2)
    setattr(cfg.action if field == "gait_change_cycles" else cfg.commands, field, value)
    with pytest.raises(ValueError, match=message):
        cfg.validate()


def test_a_gait_conditioned_run_changes_gaits_within_episodes_only_after_its_first_stage(tmp_path):
    from leglab.policies.ppo_cfg import PPOCfg
    from leglab.policies.train import Trainer

    cfg = EnvCfg(num_envs=8, gait="trot", episode_s=60.0)
    cfg.commands.gaits = ("trot", "pace")
    cfg.commands.gait_change_s = (0.1, 0.2)
    cfg.commands.resample_s = 0.1
    ppo = PPOCfg(num_steps_per_env=8)
    cfg.commands.changes_from_steps = 2 * 8 * 8  # after two iterations
    cfg.commands.gait_changes_from_steps = None  # the gaits change from then too
    trainer = Trainer(cfg, ppo, tmp_path / "run", quiet=True)
    env = trainer.env
    assert not env.command.within_episodes
    assert env.command.describe(0) == "drawn at each reset"  # what the page says meanwhile
    gait, cmd = env.command.gait_idx.copy(), env.command.values.copy()
    zero = torch.zeros(8, env.num_actions)
    for _ in range(20):  # 0.4 s: without the stage, every world would have drawn again
        env.step(zero)
    kept = ~env.terminated & (env.episode_length_buf.numpy() >= 20)
    assert np.array_equal(env.command.gait_idx[kept], gait[kept]) and np.allclose(
        env.command.values[kept], cmd[kept]
    )
    trainer.run(iterations=2)
    assert env.command.within_episodes  # the run now holds 128 env steps
    gait = env.command.gait_idx.copy()
    for _ in range(20):
        env.step(zero)
    assert (env.command.gait_idx != gait).any()
    single = EnvCfg(num_envs=2)  # a one-gait run resamples its commands from the start, as before
    assert Trainer(single, ppo, tmp_path / "one", quiet=True).env.command.within_episodes


def test_the_gait_observation_moves_to_the_new_gait_with_the_legs_and_a_reset_takes_it_at_once():
    offsets, duty = gaits.gait_tables(NAMES)
    trot, pace, bound = (NAMES.index(g) for g in ("trot", "pace", "bound"))
    blend = gaits.GaitBlend(offsets, duty, np.array([trot, trot]), 1.0)
    seen = []
    for t in range(40):
        g = pace if t >= 5 else trot
        if t == 20:  # a reset: the env snaps, then updates on its next step
            blend.snap(np.array([1]))
        blend.update(np.array([g, bound if t >= 20 else trot]))
        seen.append(blend.weights.copy())
        blend.advance(np.array([0.05, 0.05], np.float32))
    w = np.array(seen)  # (steps, worlds, gaits)
    np.testing.assert_allclose(w.sum(-1), 1.0, atol=1e-6)
    assert w[4, 0, trot] == 1.0 and w[-1, 0, pace] == pytest.approx(1.0)
    mid = w[5:25, 0, pace]
    assert 0 < mid[5] < 1 and np.all(np.diff(mid) >= 0) and np.abs(np.diff(w[:, 0], axis=0)).max() < 0.1
    # world 1 reset onto bound (a snap) at step 20: no blend from trot
    assert w[19, 1, trot] == 1.0 and w[20, 1, bound] == 1.0


def test_gait_changes_can_start_later_than_the_command_resamples(tmp_path):
    from leglab.policies.ppo_cfg import PPOCfg
    from leglab.policies.train import Trainer

    cfg = EnvCfg(num_envs=8, gait="trot", episode_s=60.0)
    cfg.commands.gaits = ("trot", "pace")
    cfg.commands.gait_change_s = (0.1, 0.2)
    cfg.commands.resample_s = 0.1
    cfg.commands.changes_from_steps = 0
    cfg.commands.gait_changes_from_steps = 2 * 8 * 8  # after two iterations
    trainer = Trainer(cfg, PPOCfg(num_steps_per_env=8), tmp_path / "run", quiet=True)
    env = trainer.env
    assert env.command.within_episodes and not env.command.gait_changes
    gait, cmd = env.command.gait_idx.copy(), env.command.values.copy()
    zero = torch.zeros(8, env.num_actions)
    for _ in range(20):  # 0.4 s: commands resample every 0.1 s, gaits keep
        env.step(zero)
    kept = ~env.terminated & (env.episode_length_buf.numpy() >= 20)
    assert kept.any() and np.array_equal(env.command.gait_idx[kept], gait[kept])
    assert not np.allclose(env.command.values[kept], cmd[kept])
    trainer.run(iterations=2)
    assert env.command.gait_changes
    gait = env.command.gait_idx.copy()
    for _ in range(20):
        env.step(zero)
    assert (env.command.gait_idx != gait).any()
    bad = EnvCfg()
    bad.commands.gait_changes_from_steps = -1
    with pytest.raises(ValueError, match="gait_changes_from_steps"):
        bad.validate()


def test_a_reset_with_start_fade_stands_then_fades_the_gait_in_over_a_cycle():
    offsets, duty = gaits.gait_tables(NAMES)
    step = NAMES.index("step")
    blend = gaits.GaitBlend(offsets, duty, np.array([step, step]), 1.0, start_fade=True)
    blend.snap(np.array([0]))
    blend.update(np.array([step, step]))
    assert blend.gain[0] == 0.0 and blend.gain[1] == 1.0  # only the reset world starts from standing
    assert np.allclose(blend.offsets, offsets[step]) and np.allclose(
        blend.weights[0], blend.table_onehot[step]
    )
    phase = gaits.leg_phases(np.zeros(2, np.float32), blend.offsets)
    assert blend.desired_contact(phase)[0].all()  # every foot down while the gain is under one half
    gains = []
    for _ in range(12):
        blend.advance(np.full(2, 0.1, np.float32))
        blend.update(np.array([step, step]))
        gains.append(float(blend.gain[0]))
    assert np.all(np.diff(gains) >= 0) and gains[4] < 1.0 and gains[9] == 1.0  # over one cycle, then held
    assert max(np.diff([0.0, *gains])) < 0.2  # no jump
    plain = gaits.GaitBlend(offsets, duty, np.array([step]), 1.0)
    plain.snap(np.array([0]))
    plain.update(np.array([step]))
    assert plain.gain[0] == 1.0  # without it a reset starts mid-gait, as before


def test_gait_conditioned_runs_fade_in_at_a_reset_and_single_gait_runs_do_not():
    multi = EnvCfg(num_envs=2)
    multi.commands.gaits = ("trot", "pace")
    assert VelocityEnv(multi).start_fade and not VelocityEnv(EnvCfg(num_envs=2)).start_fade
    multi.action.start_fade = False
    assert not VelocityEnv(multi).start_fade


def test_a_gait_conditioned_pace_strides_further_and_the_gain_moves_with_the_blend():
    cfg = EnvCfg(num_envs=32, gait="trot")
    cfg.commands.gaits = ("trot", "pace")
    env = VelocityEnv(cfg)
    trot, pace = env.gait_names.index("trot"), env.gait_names.index("pace")
    assert env.gait_stride[pace] == CONDITIONED_STRIDES["pace"] > env.gait_stride[trot] == 1.0
    env.command.hold({"vx": 0.5}, "trot")
    env.reset_now(np.arange(32))
    zero = torch.zeros(32, env.num_actions)
    steps, reach = [], []
    for t in range(200):
        if t == 100:  # past the start's fade-in
            env.command.apply(np.arange(32), "gait", "pace")
        prev = env.a_ff.copy()
        env.step(zero)
        kept = ~env.terminated
        steps.append(np.abs(env.a_ff - prev)[kept].max(initial=0.0))
        reach.append(np.abs(env.stride_feet[..., 0]).max())  # the longest fore-aft foot offset [m]
    assert np.allclose(env.blend.stride, CONDITIONED_STRIDES["pace"])
    # the same command strides 2.5 times as far under pace (half a stride either way of the foot's rest)
    gain = CONDITIONED_STRIDES["pace"]
    assert max(reach[-25:]) == pytest.approx(gain * max(reach[75:100]), rel=0.05)
    assert max(steps[100:140]) <= 1.2 * max(max(steps[50:100]), max(steps[150:]))


def test_one_gait_runs_keep_one_stride_unless_told_and_old_runs_load_as_they_trained():
    one = VelocityEnv(EnvCfg(num_envs=2, gait="pace"))
    assert np.all(one.gait_stride == 1.0)  # the conditioned gains apply to gait-conditioned runs only
    told = EnvCfg(num_envs=2, gait="pace")
    told.action.gait_strides = {"pace": 1.5}
    gains = dict(zip(one.gait_names, VelocityEnv(told).gait_stride, strict=True))
    assert gains["pace"] == 1.5 and gains["trot"] == 1.0
    multi = EnvCfg(num_envs=2)
    multi.commands.gaits = ("trot", "pace")
    saved = multi.to_dict()
    del saved["action"]["gait_strides"]  # a run saved before per-gait strides had one gain for all
    old = EnvCfg.from_dict(saved)
    assert old.action.gait_strides == {} and old.action.stride_for("pace", conditioned=True) == 1.0
    # a run now saves the table its None stood for, and one saved with None loads the table it trained with
    saved = multi.to_dict()
    assert saved["action"]["gait_strides"] == CONDITIONED_STRIDES  # every gait's, as the env built it
    reloaded = VelocityEnv(EnvCfg.from_dict(saved)).gait_stride
    assert np.array_equal(
        reloaded, VelocityEnv(multi).gait_stride
    )  # pronk too, though trot + pace never draw it
    assert EnvCfg.from_dict(saved).action.stride_for("pace", conditioned=True) == CONDITIONED_STRIDES["pace"]
    saved["action"]["gait_strides"] = None
    assert EnvCfg.from_dict(saved).action.stride_for("pace", conditioned=True) == 2.0
    one_saved = EnvCfg(num_envs=2, gait="pace").to_dict()
    assert one_saved["action"]["gait_strides"] == {}


def test_a_five_gait_run_draws_pronk_twice_as_often_and_saves_the_odds_it_drew_by():
    cfg = EnvCfg(num_envs=4000, gait="trot")
    cfg.commands.gaits = ("step", "trot", "pace", "bound", "pronk")
    env = VelocityEnv(cfg)
    share = np.bincount(env.command.gait_idx, minlength=len(env.gait_names)) / 4000
    pronk, trot = env.gait_names.index("pronk"), env.gait_names.index("trot")
    assert share[pronk] == pytest.approx(2 / 6, abs=0.03) and share[trot] == pytest.approx(1 / 6, abs=0.03)
    assert cfg.to_dict()["commands"]["gait_draw_weights"] == {"pronk": 2.0}
    # a set without pronk draws evenly, and a run saved before the odds drew evenly too
    two = EnvCfg(num_envs=2)
    two.commands.gaits = ("trot", "pace")
    assert two.commands.draw_weights() == {}
    saved = cfg.to_dict()
    del saved["commands"]["gait_draw_weights"]
    assert EnvCfg.from_dict(saved).commands.draw_weights() == {}


@pytest.mark.parametrize(
    ("strides", "message"),
    [
        ({"gallop": 2.0}, "gait_strides names an unknown gait 'gallop'; valid gaits: "),
        ({"pace": -1.0}, r"gait_strides\['pace'\] must be a finite gain ≥ 0"),
        ({"pace": float("nan")}, r"gait_strides\['pace'\] must be a finite gain ≥ 0"),
    ],
)
def test_a_gait_stride_for_no_gait_or_out_of_range_is_a_one_line_error(strides, message):
    cfg = EnvCfg(num_envs=2)
    cfg.action.gait_strides = strides
    with pytest.raises(ValueError, match=message):
        cfg.validate()


def _phase_moves(a: str, b: str, align: bool, per_step: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """Each leg's total offset move over a change from `a` to `b` [cycles], and the offsets after it."""
    offsets, duty = gaits.gait_tables(NAMES)
    blend = gaits.GaitBlend(offsets, duty, np.array([NAMES.index(a)]), 1.0, align=align)
    start, moved = blend.offsets.copy(), np.zeros(offsets.shape[1])
    for _ in range(40):
        prev = blend.offsets.copy()
        blend.update(np.array([NAMES.index(b)]))
        moved += np.mod(blend.offsets[0] - prev[0] + 0.5, 1.0) - 0.5
        blend.advance(np.array([per_step], np.float32))
    assert np.abs(np.mod(start[0] + moved - blend.offsets[0] + 0.5, 1.0) - 0.5).max() < 1e-5
    return moved, blend.offsets[0]


def test_an_aligned_change_moves_every_leg_least_and_arrives_at_the_new_gait():
    offsets, _ = gaits.gait_tables(NAMES)
    moving = [g for g in NAMES if g != "stand"]
    for a in moving:
        for b in moving:
            if a == b:
                continue
            plain, _ = _phase_moves(a, b, align=False)
            aligned, end = _phase_moves(a, b, align=True)
            assert np.abs(aligned).max() <= np.abs(plain).max() + 1e-6, (a, b)
            # the new gait is its offsets' differences: every leg at the same distance from its table offset
            off = np.mod(end - offsets[NAMES.index(b)] + 0.5, 1.0) - 0.5
            assert np.ptp(off) < 1e-5, (a, b, end)
    # bound → pronk: each pair a quarter cycle opposite ways, not the hind pair half a cycle alone
    plain, _ = _phase_moves("bound", "pronk", align=False)
    aligned, _ = _phase_moves("bound", "pronk", align=True)
    assert np.abs(plain).max() == pytest.approx(0.5) and np.abs(aligned) == pytest.approx(np.full(4, 0.25))


def test_a_reset_drops_the_aligned_shift_and_old_runs_change_gaits_as_they_trained():
    offsets, duty = gaits.gait_tables(NAMES)
    bound, pronk = NAMES.index("bound"), NAMES.index("pronk")
    blend = gaits.GaitBlend(offsets, duty, np.array([bound, bound]), 1.0, align=True)
    blend.update(np.array([pronk, pronk]))
    assert np.abs(blend.shift) == pytest.approx([0.25, 0.25])
    blend.snap(np.array([1]))
    blend.update(np.array([pronk, bound]))
    assert blend.shift[1] == 0.0 and np.allclose(blend.offsets[1], offsets[bound])
    saved = EnvCfg(num_envs=2).to_dict()
    del saved["action"]["gait_change_align"]  # a run saved before aligned changes
    assert EnvCfg.from_dict(saved).action.gait_change_align is False
    assert EnvCfg().action.gait_change_align is True
    # and one saved before late gait changes changed gaits with its resamples, in every episode
    del saved["commands"]["gait_changes_from_steps"], saved["commands"]["gait_change_share"]
    old = EnvCfg.from_dict(saved).commands
    assert old.gait_changes_from_steps is None and old.gait_change_share == 1.0
    assert EnvCfg().commands.gait_changes_from_steps == 17_000_000


def test_a_biped_s_lift_moves_with_the_blend_from_a_low_walk_to_a_march():
    names = tuple(gaits.GAIT_TABLES[2])
    offsets, duty = gaits.gait_tables(names, 2)
    lifts = gaits.gait_lifts(names, 2)
    a, b = names.index("level_walk"), names.index("march")
    assert lifts[b] / lifts[a] > 2.5  # 1.6 against 0.6
    n, per_step = 256, 0.01
    clock = np.random.default_rng(0).random(n).astype(np.float32)
    blend = gaits.GaitBlend(offsets, duty, np.full(n, a), 1.0, lift=lifts)
    blended, at_once = [], []
    for t in range(400):
        gait = np.full(n, b if t >= 50 else a)
        blend.update(gait)
        shape = gaits.swing_lift(gaits.leg_phases(clock, blend.offsets), blend.duty) * blend.gain[:, None]
        blended.append(shape * blend.lift[:, None])
        at_once.append(shape * lifts[gait][:, None])  # the commanded gait's lift, as before the blend had it
        clock = np.mod(clock + per_step, 1.0)
        blend.advance(np.full(n, per_step, np.float32))
    steps = np.abs(np.diff(np.array(blended), axis=0)).max(axis=(1, 2))
    jumps = np.abs(np.diff(np.array(at_once), axis=0)).max(axis=(1, 2))
    assert steps[49:160].max() <= 1.2 * steps[200:].max()  # no larger than the march's own steps
    assert jumps[49] > 1.5 * steps[200:].max()
    assert blend.lift == pytest.approx(np.full(n, lifts[b]))


def test_a_change_waits_for_the_gait_s_phase_to_pass_its_start_and_a_reset_does_not():
    offsets, duty = gaits.gait_tables(NAMES)
    trot, pace, bound = NAMES.index("trot"), NAMES.index("pace"), NAMES.index("bound")
    per_step = 0.05
    clock = np.array([0.1, 0.6, 0.6], np.float32)  # the first world a tenth of a cycle past 0
    blend = gaits.GaitBlend(offsets, duty, np.full(3, trot), 1.0, align=True, start_phase=0.0)
    blend.update(np.full(3, trot), clock)
    started = [None, None, None]
    blend.snap(np.array([2]))  # the third world resets into pace: at once, with no wait
    for t in range(40):
        blend.update(np.full(3, pace), clock)
        for k in range(3):
            if started[k] is None and blend.target[k] == pace:
                started[k] = (t, float(clock[k]))
        if t == 0:
            assert (blend.target != pace).tolist() == [True, True, False]  # two wait, the reset does not
        clock = np.mod(clock + per_step, 1.0).astype(np.float32)
        blend.advance(np.full(3, per_step, np.float32))
    # the first world waits 0.9 cycle (18 steps), the second 0.4 (8); each starts at phase 0 of trot
    assert [s[0] for s in started] == [18, 8, 0]
    assert started[0][1] == pytest.approx(0.0, abs=1e-5) and started[1][1] == pytest.approx(0.0, abs=1e-5)
    assert (blend.target == pace).all()
    # the next change waits for the phase of the gait as the legs walk it now: the clock plus the shift
    c = float(blend.shift[0])
    assert c != 0.0  # trot → pace moves each leg a quarter cycle
    clock = np.full(3, np.mod(0.2 - c, 1.0), np.float32)
    blend.update(np.full(3, pace), clock)
    t = 0
    while blend.target[0] != bound:
        clock = np.mod(clock + per_step, 1.0).astype(np.float32)
        blend.advance(np.full(3, per_step, np.float32))
        blend.update(np.full(3, bound), clock)
        t += 1
    assert t == 16 and np.mod(clock[0] + c, 1.0) == pytest.approx(0.0, abs=1e-5)  # 0.8 cycle: 0.2 → 1.0
    # without a start phase a change starts at once, as before
    plain = gaits.GaitBlend(offsets, duty, np.array([trot]), 1.0, align=True)
    plain.update(np.array([pace]), np.array([0.3], np.float32))
    assert plain.target[0] == pace


def test_the_start_phase_is_saved_with_the_run_and_runs_saved_before_it_change_gaits_at_once():
    cfg = EnvCfg(num_envs=4, gait="trot")
    cfg.action.gait_change_phase = 0.25
    saved = cfg.to_dict()
    assert EnvCfg.from_dict(saved).action.gait_change_phase == 0.25
    del saved["action"]["gait_change_phase"]
    assert EnvCfg.from_dict(saved).action.gait_change_phase is None
    cfg.commands.gaits = ("trot", "pace")
    assert VelocityEnv(cfg).blend.start_phase == 0.25
    cfg.action.gait_change_phase = None
    assert VelocityEnv(cfg).blend.start_phase is None
