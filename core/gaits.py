"""Oscillator gait library for instruction learning (seed 000, "Instruction Learning Framework").

Each leg i runs a phase φ_i = frac(t / T + offset_i). A leg is in stance while φ_i < duty and in
swing after, where the feedforward lifts the foot along `swing_profile`. Gaits differ only by their
phase offsets and duty factor, as in MuJoCo Playground's and Walk These Ways' phase tables. A table
belongs to a leg count: a quadruped's offsets are for (FL, FR, RL, RR), a biped's for (left, right).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Gait:
    name: str
    offsets: tuple[float, ...]
    """phase offset of each leg, in the robot's `legs` order, in cycles"""
    duty: float
    """fraction of the cycle a foot is on the ground"""
    lift: float = 1.0
    """the feedforward's amplitude relative to the nominal one (a march lifts high, a level walk low)"""


def _table(*gaits: Gait) -> dict[str, Gait]:
    return {g.name: g for g in gaits}


GAIT_TABLES: dict[int, dict[str, Gait]] = {
    4: _table(
        Gait("stand", (0.0, 0.0, 0.0, 0.0), 1.0),
        # lateral-sequence walk in place: one foot at a time, FL → RR → FR → RL
        Gait("step", (0.0, 0.5, 0.75, 0.25), 0.75),
        Gait("trot", (0.0, 0.5, 0.5, 0.0), 0.5),
        Gait("pace", (0.0, 0.5, 0.0, 0.5), 0.5),
        Gait("bound", (0.0, 0.0, 0.5, 0.5), 0.5),
        Gait("pronk", (0.0, 0.0, 0.0, 0.0), 0.5),
    ),
    # seed 000's six biped gaits by instruction (stepping, walking, level walking, march walking, jumping,
    # hopping): the seed shows them as clips, so the tables are ours. The walks alternate the legs with a double
    # support phase; a level walk keeps the feet low and the trunk level, a march lifts the knees high; a
    # jump takes off from both feet with a long flight (0.2 s at the 0.5 s period), a hop is a quick small
    # spring on both (0.12 s of flight at its own 0.4 s period: ActionCfg.gait_periods).
    2: _table(
        Gait("stand", (0.0, 0.0), 1.0),
        Gait("step", (0.0, 0.5), 0.5),
        Gait("walk", (0.0, 0.5), 0.6),
        Gait("level_walk", (0.0, 0.5), 0.65, lift=0.6),
        Gait("march", (0.0, 0.5), 0.5, lift=1.6),
        Gait("jump", (0.0, 0.0), 0.6, lift=1.3),
        Gait("hop", (0.0, 0.0), 0.7),
    ),
}
GAITS = GAIT_TABLES[4]
GAIT_NAMES: tuple[str, ...] = tuple(GAITS)
"""the quadruped gaits (the default robot's)"""


def gait_names_for(num_legs: int) -> tuple[str, ...]:
    return tuple(_gaits_for(num_legs))


def _gaits_for(num_legs: int) -> dict[str, Gait]:
    if num_legs in GAIT_TABLES:
        return GAIT_TABLES[num_legs]
    # any other leg count: a symmetric walk in two alternating groups. Legs come in (left, right) pairs front
    # to back, so neighbours alternate along each side and across (a hexapod's tripod gait)
    if num_legs % 2 == 0:
        alt = tuple(0.5 * ((i // 2 + i % 2) % 2) for i in range(num_legs))
    else:
        alt = tuple(0.5 * (i % 2) for i in range(num_legs))
    return _table(Gait("stand", (0.0,) * num_legs, 1.0), Gait("step", alt, 0.5), Gait("walk", alt, 0.6))


def default_gait(num_legs: int) -> str:
    """The gait a robot trains without --gait: trot where its table has one, else walk."""
    return "trot" if "trot" in _gaits_for(num_legs) else "walk"


def get_gait(name: str, num_legs: int = 4) -> Gait:
    table = _gaits_for(num_legs)
    if name not in table:
        raise ValueError(f"unknown gait {name!r} for {num_legs} legs; valid gaits: {', '.join(table)}")
    return table[name]


def gait_tables(names: tuple[str, ...], num_legs: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (G, legs) and duty factors (G,) for vectorised lookup by gait index."""
    gaits = [get_gait(n, num_legs) for n in names]
    return (
        np.array([g.offsets for g in gaits], dtype=np.float32).reshape(len(gaits), num_legs),
        np.array([g.duty for g in gaits], dtype=np.float32),
    )


def gait_lifts(names: tuple[str, ...], num_legs: int = 4) -> np.ndarray:
    """Each gait's amplitude relative to the nominal one (G,)."""
    return np.array([get_gait(n, num_legs).lift for n in names], dtype=np.float32)


def leg_phases(clock: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Per-leg phase in [0, 1): clock (N,) in cycles, offsets (N, legs)."""
    return np.mod(clock[:, None] + offsets, 1.0)


def swing_profile(s: np.ndarray) -> np.ndarray:
    """Lift in [0, 1] over swing progress s ∈ [0, 1]: the square root of a half sine, peak at s = 0.5.

    It rises steeply at both ends, so the foot leaves and meets the ground on the gait's schedule despite
    the PD lag (measured: reports/gaits/NOTES.md).
    """
    return np.sqrt(np.sin(np.pi * np.clip(s, 0.0, 1.0)))


def swing_lift(phase: np.ndarray, duty: np.ndarray, lead: float = 0.0) -> np.ndarray:
    """Lift (N, legs) for each leg; duty (N,) or (N, 1).

    The lift starts `lead` cycles before the schedule's swing (φ = duty − lead) and ends with it (φ = 1):
    a PD-driven foot leaves the ground that much late. Gaits without a swing (duty 1) never lift.
    """
    duty = np.asarray(duty, dtype=np.float32).reshape(-1, 1)
    start = np.where(duty < 1.0, duty - lead, 1.0)
    s = (phase - start) / np.maximum(1.0 - start, 1e-6)
    return np.where(phase >= start, swing_profile(s), 0.0).astype(np.float32)


def desired_contact(phase: np.ndarray, duty: np.ndarray) -> np.ndarray:
    """Boolean (N, legs): which feet the gait wants on the ground."""
    return phase < np.asarray(duty).reshape(-1, 1)


def feedforward(
    phase: np.ndarray,
    duty: np.ndarray,
    amplitude: np.ndarray,
    leg_of_joint: tuple[int, ...],
    joint_dirs: tuple[float, ...],
    lead: float = 0.0,
) -> np.ndarray:
    """Joint-space feedforward a_ff (N, joints) added to q0.

    amplitude (N,) is the swing joint's flexion at peak lift [rad]; every joint of the leg moves by its
    direction times it (a quadruped's calf by −2, which keeps the foot under the hip while it rises).
    """
    lift = swing_lift(phase, duty, lead) * np.asarray(amplitude, dtype=np.float32).reshape(-1, 1)
    return lift_to_joints(lift, leg_of_joint, joint_dirs)


def lift_to_joints(
    lift: np.ndarray, leg_of_joint: tuple[int, ...], joint_dirs: tuple[float, ...]
) -> np.ndarray:
    """Joint offsets (N, joints) for each leg's lift (N, legs), given as the swing joint's flexion [rad]."""
    return (lift[:, list(leg_of_joint)] * np.asarray(joint_dirs, dtype=np.float32)).astype(np.float32)


ALIGN_STEPS = 96
"""the common shifts `least_move_shift` tries, evenly round the cycle (quarters and thirds among them)"""


def least_move_shift(frm: np.ndarray, to: np.ndarray) -> np.ndarray:
    """(N,) the shift c [cycles, in [−½, ½)] of the offsets `to` (N, legs) that makes the largest per-leg move
    from `frm`, the shortest way round, least; among equals the least mean square move, then the smallest
    |c|, so a change that no shift improves keeps c = 0."""
    c = np.mod(np.arange(ALIGN_STEPS) / ALIGN_STEPS + 0.5, 1.0) - 0.5  # (K,) in [−½, ½)
    d = np.abs(np.mod(to[:, None, :] + c[None, :, None] - frm[:, None, :] + 0.5, 1.0) - 0.5)  # (N, K, legs)
    # lexicographic by a weighted sum: the terms' units are cycles, cycles² and cycles, all under 1
    score = d.max(axis=2) + 1e-3 * (d * d).mean(axis=2) + 1e-6 * np.abs(c)[None, :]
    return c[np.argmin(score, axis=1)].astype(np.float32)


class GaitBlend:
    """Each world's current phase offsets, duty and swing gain, moving to a newly commanded gait over `cycles`.

    A gait change that jumped the offsets at once would put a leg in mid-swing onto a stance schedule (the
    gait-conditioned policy then learned to stand: reports/gaits/NOTES.md). Instead each leg's offset moves
    by the shortest way round the cycle, with a smoothstep over `cycles` of the clock, and the duty follows.
    Standing has no swing: entering it fades the lift out (gain 1 → 0) at the old duty, leaving it fades in.
    A world that resets takes its gait at once (`snap`); with `start_fade` its lift then fades in from
    standing, as leaving stand does, with the offsets, duty and weights already its gait's. A per-gait
    feedforward lead (`lead`, cycles), stride gain (`stride`) and lift (`lift`, the gait's `Gait.lift`) move
    with the duty, so a change between gaits that lead, stride or lift by different amounts does not jump
    the feedforward.

    With `align`, a change first shifts the new gait's offsets all by one amount (`ALIGN_STEPS` candidates
    round the cycle), the one whose largest per-leg move is least: a gait is its offsets' differences, so
    every leg's phase may move by the same amount. Bound → pronk then moves the front pair a quarter cycle one
    way and the hind pair a quarter the other, where the shortest way alone moves the hind pair half a cycle
    and leaves the front; trot ↔ pace ↔ bound likewise. The shift stays with the world (`shift`) until its
    next change or reset.

    With `start_phase`, a commanded change waits until the phase of the gait the world walks (`gait_clock`:
    `update`'s `clock` plus the world's shift) next passes that phase [cycles], so every change starts at the
    same point of the gait's cycle, wherever in it the command came; a reset still takes its gait at once.
    The wait is under one cycle of the old gait.
    """

    def __init__(
        self,
        offsets: np.ndarray,
        duty: np.ndarray,
        gait_idx: np.ndarray,
        cycles: float = 1.0,
        lead: np.ndarray | None = None,
        start_fade: bool = False,
        stride: np.ndarray | None = None,
        align: bool = False,
        lift: np.ndarray | None = None,
        start_phase: float | None = None,
    ):
        self.table_offsets = offsets.astype(np.float32)
        """(G, legs) every gait's offsets"""
        self.table_duty = duty.astype(np.float32)
        self.table_lead = np.zeros(len(duty), np.float32) if lead is None else lead.astype(np.float32)
        """(G,) how far each gait's feedforward runs ahead of its schedule [cycles]"""
        self.table_stride = np.ones(len(duty), np.float32) if stride is None else stride.astype(np.float32)
        """(G,) each gait's stride gain (`ActionCfg.stride_for`)"""
        self.table_lift = np.ones(len(duty), np.float32) if lift is None else lift.astype(np.float32)
        """(G,) each gait's lift relative to the nominal amplitude (`gait_lifts`)"""
        self.table_gain = (duty < 1.0).astype(np.float32)
        """(G,) 0 for a gait without swing (stand)"""
        self.cycles = cycles
        """how long a change takes, in gait cycles"""
        self.start_fade = start_fade
        """a reset starts from standing and fades the lift in over `cycles`"""
        self.align = align
        """a change shifts the new gait's offsets by the common amount that moves the legs least"""
        self.start_phase = None if start_phase is None else float(start_phase) % 1.0
        """the gait's phase [cycles] at which a commanded change starts (None: at once)"""
        self._clock: np.ndarray | None = None
        """the gait's phase `update` saw last, to tell when it passed `start_phase` (kept only with one); a
        world whose commanded gait differs from `target` after `update` is waiting for it"""
        self.target = gait_idx.copy()
        self.shift = np.zeros(len(gait_idx), np.float32)
        """(N,) the common shift [cycles] of each world's offsets from its gait's (0 without `align`)"""
        self.offsets = self.table_offsets[gait_idx].copy()
        self.duty = self.table_duty[gait_idx].copy()
        self.gain = self.table_gain[gait_idx].copy()
        self.lead = self.table_lead[gait_idx].copy()
        """(N,) each world's feedforward lead [cycles]"""
        self.stride = self.table_stride[gait_idx].copy()
        """(N,) each world's stride gain, moving with the duty as the lead does"""
        self.lift = self.table_lift[gait_idx].copy()
        """(N,) each world's lift relative to the nominal amplitude, moving likewise"""
        self.table_onehot = np.eye(len(duty), dtype=np.float32)
        """(G, G) each gait's one-hot"""
        self.weights = self.table_onehot[gait_idx]
        """(N, G) how far each world is in each gait: the commanded gait's one-hot, moving over a change from
        the old gait's as the offsets do (the policy's `gait` observation, so it sees where the legs are)"""
        self._from = (
            self.offsets.copy(),
            self.duty.copy(),
            self.gain.copy(),
            self.lead.copy(),
            self.stride.copy(),
            self.lift.copy(),
        )
        self._from_weights = self.weights.copy()
        self.progress = np.ones(len(gait_idx), np.float32)
        """(N,) how far each world's change has gone, 0 → 1"""
        self._snap = np.zeros(len(gait_idx), bool)

    def snap(self, ids: np.ndarray) -> None:
        """Worlds `ids` take their next commanded gait at once (a reset)."""
        self._snap[ids] = True

    def advance(self, cycles: np.ndarray) -> None:
        """The clock moved by `cycles` (N,) of each world's gait cycle."""
        self.progress = np.minimum(self.progress + cycles / self.cycles, 1.0).astype(np.float32)

    def gait_clock(self, clock: np.ndarray) -> np.ndarray:
        """(N,) the phase of each world's gait: its clock moved by its shift, i.e. the phase of every leg
        whose offset in the gait's table is 0 (the first leg's, in every quadruped gait)."""
        return np.mod(clock + self.shift, 1.0).astype(np.float32)

    def passed_start(self, clock: np.ndarray | None) -> np.ndarray:
        """(N,) worlds whose gait phase passed `start_phase` since the last `update`, at `clock` (N,) (all of
        them without a start phase, none before the first clock is seen)."""
        n = len(self.target)
        if self.start_phase is None:
            return np.ones(n, bool)
        if clock is None or self._clock is None:
            return np.zeros(n, bool)
        c0, c1, p = self._clock, self.gait_clock(clock), self.start_phase
        # the half-open interval (c0, c1] of the cycle, the way round it the clock went
        return np.where(c1 >= c0, (c0 < p) & (p <= c1), (p > c0) | (p <= c1))

    def update(self, gait_idx: np.ndarray, clock: np.ndarray | None = None) -> None:
        """Follow the commanded gait per world; call before reading `offsets`, `duty` and `gain`. `clock`
        (N,) [cycles] is each world's gait clock, which a `start_phase` waits on."""
        new = np.flatnonzero(((gait_idx != self.target) & self.passed_start(clock)) | self._snap)
        fo, fd, fg, fl, fs, fh = self._from
        if new.size:
            self.target[new] = gait_idx[new]
            fo[new], fd[new], fg[new], fl[new], fs[new], fh[new] = (
                self.offsets[new],
                self.duty[new],
                self.gain[new],
                self.lead[new],
                self.stride[new],
                self.lift[new],
            )
            self._from_weights[new] = self.weights[new]
            moving = new[~self._snap[new]]
            if self.align and moving.size:
                self.shift[moving] = least_move_shift(
                    self.offsets[moving], self.table_offsets[self.target[moving]]
                )
            # a world that reset has no "from": it starts on its gait
            snap = new[self._snap[new]]
            self.shift[snap] = 0.0
            g = self.target[snap]
            fo[snap], fd[snap], fg[snap] = self.table_offsets[g], self.table_duty[g], self.table_gain[g]
            fl[snap], fs[snap], fh[snap] = self.table_lead[g], self.table_stride[g], self.table_lift[g]
            self._from_weights[snap] = self.table_onehot[g]
            if self.start_fade:  # the reset world fades in from a gain of 0, as a change out of stand does
                fg[snap] = 0.0
            self.progress[new] = np.where(self._snap[new], 0.0 if self.start_fade else 1.0, 0.0)
            self._snap[new] = False
        g = self.target
        to_off = self.table_offsets[g] + self.shift[:, None]
        to_duty, to_gain = self.table_duty[g], self.table_gain[g]
        # a swingless gait has no duty of its own: blend the duty only between gaits that swing
        to_duty = np.where(to_gain > 0, to_duty, fd)
        from_duty = np.where(fg > 0, fd, to_duty)
        s = self.progress * self.progress * (3.0 - 2.0 * self.progress)  # smoothstep
        delta = np.mod(to_off - fo + 0.5, 1.0) - 0.5  # the shortest way round, in (−½, ½]
        self.offsets = np.mod(fo + delta * s[:, None], 1.0).astype(np.float32)
        self.duty = (from_duty + (to_duty - from_duty) * s).astype(np.float32)
        self.gain = (fg + (to_gain - fg) * s).astype(np.float32)
        self.lead = (fl + (self.table_lead[g] - fl) * s).astype(np.float32)
        self.stride = (fs + (self.table_stride[g] - fs) * s).astype(np.float32)
        self.lift = (fh + (self.table_lift[g] - fh) * s).astype(np.float32)
        to_w = self.table_onehot[g]
        self.weights = (self._from_weights + (to_w - self._from_weights) * s[:, None]).astype(np.float32)
        if self.start_phase is not None and clock is not None:
            self._clock = self.gait_clock(
                clock
            )  # with the shift just set: the next wait reads the new offsets

    def desired_contact(self, phase: np.ndarray) -> np.ndarray:
        """(N, legs) feet on the ground by schedule; a gait fading to or from standing keeps them all down
        while its gain is under one half."""
        return (phase < self.duty[:, None]) | (self.gain[:, None] < 0.5)
