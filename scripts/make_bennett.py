"""Write robots/bennett.xml: seed 003's overconstrained quadruped, each leg a Bennett linkage closed by a
MuJoCo `connect` constraint. Run from the repository root: python scripts/make_bennett.py

The Bennett conditions (seed 003, eq. 1-4): a12 = a34 = a, a23 = a41 = b, α12 = α34 = α, α23 = α41 = β,
sin α / a = sin β / b, no joint offsets. The seed gives neither lengths nor twists, so a, b and α are ours;
β follows from eq. 3. The loop is solved for its joint angles at the built stance, and every body is built
at that stance with the world's orientation, so each joint's `ref` is its angle there.
"""

from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

A, B = 0.16, 0.20
"""link lengths a (links 12, 34) and b (links 23, 41) [m]"""
ALPHA = np.radians(40.0)
BETA = np.pi - np.arcsin(B * np.sin(ALPHA) / A)
"""twists: sin α / a = sin β / b (the supplement of the small root, the branch whose diagonal spans a leg)"""
THETA1 = 1.8
"""the loop's angle at joint 1 in the built stance [rad]: a 0.24 m diagonal from the hip to the foot"""
DEFAULT = (np.radians(45.0), np.radians(25.0), np.radians(20.0))
"""seed 003's reptile start pose: hip, coaxial-1, coaxial-2"""
SOLREF = 0.01
"""the loop constraints' time constant [s]: two physics steps, the stiffest MuJoCo keeps stable"""
HIPS = {"FL": (0.17, 0.075), "FR": (0.17, -0.075), "RL": (-0.17, 0.075), "RR": (-0.17, -0.075)}


def rz(t):
    c, s = np.cos(t), np.sin(t)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def link(a, al):
    c, s = np.cos(al), np.sin(al)
    m = np.eye(4)
    m[1:3, 1:3] = [[c, -s], [s, c]]
    m[0, 3] = a
    return m


def loop_frames(theta1):
    """Joint positions and axes P_i, Z_i (i = 1..4) of the closed loop in joint 1's frame."""
    lengths, twists = (A, B, A, B), (ALPHA, BETA, ALPHA, BETA)

    def chain(t):
        f, out = np.eye(4), []
        for i in range(4):
            out.append(f.copy())
            f = f @ rz(t[i]) @ link(lengths[i], twists[i])
        return out, f

    def residual(x):
        _, f = chain([theta1, *x])
        return np.concatenate([f[:3, 3], (f[:3, :3] - np.eye(3)).ravel()])

    sol = least_squares(residual, [2.0, -1.5, -2.0], xtol=1e-14, ftol=1e-14)
    assert sol.cost < 1e-16, "the loop does not close"
    frames, _ = chain([theta1, *sol.x])
    return [f[:3, 3] for f in frames], [f[:3, 2] for f in frames]


def rot_x(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def leg_xml(name: str, x: float, y: float) -> tuple[str, str, float]:
    """A leg's bodies, its loop's constraint, and its foot's height below the hip [m] (negative)."""
    side = 1.0 if y > 0 else -1.0
    P, Z = loop_frames(THETA1)
    # mount: joint 1's axis along the robot's y, pointing inward (the loop's sideways reach then tucks the foot
    # in under the splayed leg), the foot straight below the hip in the leg's own plane
    z1 = np.array([0.0, -side, 0.0])
    foot = P[2] - np.dot(P[2], Z[0]) * Z[0]
    down = foot / np.linalg.norm(foot)  # the loop direction that must point to the ground
    loop = np.stack([down, np.cross(Z[0], down), Z[0]], 1)  # loop axes in a (down, ?, z1) basis
    robot = np.stack([[0.0, 0.0, -1.0], np.cross(z1, [0.0, 0.0, -1.0]), z1], 1)
    R = rot_x(side * DEFAULT[0]) @ robot @ loop.T  # the leg splayed out by the hip's default angle
    P = [R @ p for p in P]
    Z = [R @ z for z in Z]
    hip_axis = "1 0 0"
    lo, hi = (-0.2, 1.4) if side > 0 else (-1.4, 0.2)  # from the leg straight down to well past the stance
    f = lambda v: " ".join(f"{c:.5f}" for c in v)  # noqa: E731
    xml = f"""
      <body name="{name}_hip" pos="{x} {y} 0">
        <inertial pos="0 {0.03 * side} 0" mass="0.55" diaginertia="0.0006 0.0008 0.0006"/>
        <joint name="{name}_hip_joint" axis="{hip_axis}" ref="{side * DEFAULT[0]:.5f}" range="{lo:.2f} {hi:.2f}" class="hip"/>
        <geom type="cylinder" size="0.035 0.03" pos="0 {0.03 * side} 0" zaxis="0 1 0" rgba="0.2 0.2 0.22 1"/>
        <body name="{name}_a12" pos="0 {0.06 * side} 0">
          <inertial pos="{f(P[1] / 2)}" mass="0.2" diaginertia="0.0004 0.0004 0.00005"/>
          <joint name="{name}_coax1_joint" axis="{f(Z[0])}" ref="{DEFAULT[1]:.5f}" class="coax"/>
          <geom type="capsule" fromto="0 0 0 {f(P[1])}" size="0.014"/>
          <body name="{name}_a23" pos="{f(P[1])}">
            <inertial pos="{f((P[2] - P[1]) / 2)}" mass="0.2" diaginertia="0.0006 0.0006 0.00005"/>
            <joint name="{name}_j2" axis="{f(Z[1])}" class="passive"/>
            <geom type="capsule" fromto="0 0 0 {f(P[2] - P[1])}" size="0.013"/>
            <geom name="{name}_foot" class="foot" pos="{f(P[2] - P[1])}"/>
            <site name="{name}_foot" class="foot" pos="{f(P[2] - P[1])}"/>
          </body>
        </body>
        <body name="{name}_b41" pos="0 {0.06 * side} 0">
          <inertial pos="{f(P[3] / 2)}" mass="0.15" diaginertia="0.0005 0.0005 0.00004"/>
          <joint name="{name}_coax2_joint" axis="{f(Z[0])}" ref="{DEFAULT[2]:.5f}" class="coax"/>
          <geom type="capsule" fromto="0 0 0 {f(P[3])}" size="0.012" rgba="0.55 0.55 0.6 1"/>
          <body name="{name}_b34" pos="{f(P[3])}">
            <inertial pos="{f((P[2] - P[3]) / 2)}" mass="0.15" diaginertia="0.0004 0.0004 0.00004"/>
            <joint name="{name}_j4" axis="{f(Z[3])}" class="passive"/>
            <geom type="capsule" fromto="0 0 0 {f(P[2] - P[3])}" size="0.011" rgba="0.55 0.55 0.6 1"/>
          </body>
        </body>
      </body>"""
    eq = (
        f'    <connect name="{name}_loop" body1="{name}_b34" body2="{name}_a23" anchor="{f(P[2] - P[3])}" '
        f'solref="{SOLREF} 1" solimp="0.99 0.999 0.001"/>'
    )
    return xml, eq, float(P[2][2])


def main() -> None:
    legs, eqs, acts, touch = [], [], [], []
    for name, (x, y) in HIPS.items():
        xml, eq, foot_z = leg_xml(name, x, y)
        legs.append(xml)
        eqs.append(eq)
        for j, c in (("hip", "hip"), ("coax1", "coax"), ("coax2", "coax")):
            acts.append(f'    <position name="{name}_{j}" joint="{name}_{j}_joint" class="{c}"/>')
        touch.append(f'    <touch name="{name}_touch" site="{name}_foot"/>')
    height = -foot_z + 0.02  # the foot sphere's radius
    text = f"""<!-- Generated by scripts/make_bennett.py: seed 003's overconstrained (Bennett-linkage) quadruped, robot id
     "bennett". Each leg's loop (hip → coaxial-1 → joint 2 → foot, hip → coaxial-2 → joint 4 → foot) is closed
     at the foot by a `connect` constraint. a = {A} m, b = {B} m, α = {np.degrees(ALPHA):.1f}°, β = {np.degrees(BETA):.2f}°
     (sin α / a = sin β / b). Built in the reptile stance (hip 45°, coaxial 25° and 20°); 13.8 kg. -->
<mujoco model="leglab_bennett">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>

  <default>
    <default class="robot">
      <geom contype="0" conaffinity="1" condim="3" friction="0.8 0.02 0.01" rgba="0.75 0.75 0.78 1"/>
      <joint damping="0.1" armature="0.01"/>
      <position forcelimited="true" kp="100" kv="10" forcerange="-33.5 33.5"/>
      <default class="hip">
        <position inheritrange="1"/>
      </default>
      <default class="coax">
        <joint range="-1.5 2.2"/>
        <position inheritrange="1"/>
      </default>
      <default class="passive">
        <joint damping="0.02" armature="0.001"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.02" priority="1" rgba="0.1 0.1 0.1 1"/>
        <site type="sphere" size="0.03" rgba="0 0 0 0"/>
      </default>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.42" rgb2="0.26 0.29 0.34" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>
  </asset>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0" condim="3"/>
    <body name="trunk" pos="0 0 {height:.3f}" childclass="robot">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="8.8" diaginertia="0.04 0.08 0.1"/>
      <geom name="trunk" type="box" size="0.22 0.075 0.05" rgba="0.85 0.85 0.88 1"/>
      <site name="imu" pos="0 0 0"/>
      <site name="trunk_touch" type="box" size="0.23 0.085 0.06" rgba="0 0 0 0"/>
{"".join(legs)}
    </body>
  </worldbody>

  <equality>
{chr(10).join(eqs)}
  </equality>

  <actuator>
{chr(10).join(acts)}
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <velocimeter name="local_linvel" site="imu"/>
    <framezaxis name="upvector" objtype="site" objname="imu"/>
{chr(10).join(touch)}
    <touch name="trunk_touch" site="trunk_touch"/>
  </sensor>
</mujoco>
"""
    out = Path(__file__).resolve().parents[1] / "robots" / "bennett.xml"
    out.write_text(text)
    print(f"wrote {out}: standing height {height:.3f} m")


if __name__ == "__main__":
    main()
