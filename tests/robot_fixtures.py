"""Inline legged toys for the robot-detection tests. Every name is meaningless (detection must not read them).

`toy(legs, actuators)`: a box trunk with `legs` three-joint legs (abduction about x, hip and knee about y),
each ending in a sphere (its reference pose clipped into the ranges bends the knee) and below it a body with only
a site (a frame, as converted URDFs leave), which detection must see past; position, motor or no actuators; no sensors, no keyframe and no floor unless asked.
"""

from __future__ import annotations

import numpy as np

_PAIRS = {2: [(0.0,)], 4: [(0.18,), (-0.18,)], 6: [(0.22,), (0.0,), (-0.22,)]}


def toy(
    legs: int = 4,
    actuators: str = "position",
    floor: bool = False,
    keyframe: bool = False,
    arms: bool = False,
    sensors: bool = False,
    order_seed: int = 0,
) -> str:
    rng = np.random.default_rng(order_seed)
    xs = [x for (x,) in _PAIRS[legs]]
    width = 0.09 if legs == 2 else 0.07
    mounts = [(x, s * width) for x in xs for s in (1, -1)]
    order = rng.permutation(len(mounts))  # the file's order is not the leg order
    bodies, acts, joints = [], [], []
    # a biped stands on soles; more legs stand on points
    foot = (
        'type="box" size="0.06 0.03 0.01" pos="0.01 0 0" euler="0 0.3 0"'
        if legs == 2
        else 'type="sphere" size="0.02"'
    )
    for k, i in enumerate(order):
        x, y = mounts[i]
        a, b, c = f"j{k}a", f"j{k}b", f"j{k}c"
        joints += [a, b, c]
        bodies.append(
            f"""
      <body name="p{k}" pos="{x} {y} -0.02">
        <joint name="{a}" axis="1 0 0" range="-0.6 0.6"/>
        <geom type="sphere" size="0.025" mass="0.2"/>
        <body name="q{k}" pos="0 0 0">
          <joint name="{b}" axis="0 1 0" range="0.3 1.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.015" mass="0.3"/>
          <body name="r{k}" pos="0 0 -0.12">
            <joint name="{c}" axis="0 1 0" range="-2.4 -0.6"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.012" mass="0.2"/>
            <body name="s{k}" pos="0 0 -0.12">
              <geom name="g{k}" {foot} mass="0.05"/>
              <body name="e{k}" pos="0 0 -0.02"><site size="0.005"/></body>
            </body>
          </body>
        </body>
      </body>"""
        )
    if arms:  # arms on a waist joint: held by PD, not feet (their hands hang high)
        for k, y in enumerate((0.12, -0.12)):
            joints.append(f"w{k}")
            bodies.append(
                f"""
      <body name="u{k}" pos="0 {y} 0.05">
        <joint name="w{k}" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.1" size="0.012" mass="0.1"/>
        <body name="v{k}" pos="0 0 -0.1"><geom type="sphere" size="0.015" mass="0.02"/></body>
      </body>"""
            )
    for j in joints:
        if actuators == "position":
            acts.append(f'<position joint="{j}" kp="12" kv="0.4" forcerange="-6 6"/>')
        elif actuators == "motor":
            acts.append(f'<motor joint="{j}" gear="6" ctrlrange="-1 1"/>')
    size = 0.12 if legs == 2 else 0.25
    key = ""
    if keyframe:
        nq = 7 + len(joints)
        q = ["0 0 0.3 1 0 0 0"] + ["0 0.3 -0.6" for _ in mounts] + ["0" for _ in range(2 * arms)]
        assert len(" ".join(q).split()) == nq
        key = f'<keyframe><key name="Stand_pose" qpos="{" ".join(q)}"/></keyframe>'
    touch = '<sensor><jointpos joint="j0a"/></sensor>' if sensors else ""
    return f"""
<mujoco model="toy{legs}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>
  <worldbody>
    {'<geom name="ground" type="plane" size="0 0 0.05"/>' if floor else ""}
    <body name="t" pos="0 0 0.3">
      <freejoint/>
      <geom type="box" size="{size / 2 + 0.03} 0.06 0.03" mass="2.5"/>
      {"".join(bodies)}
    </body>
  </worldbody>
  <actuator>{"".join(acts)}</actuator>
  {touch}
  {key}
</mujoco>
"""


URDF = """<?xml version="1.0"?>
<robot name="urdfbot">
  <link name="base"><inertial><mass value="2.0"/><inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.3 0.14 0.06"/></geometry></collision></link>
{legs}
</robot>
"""
_URDF_LEG = """
  <link name="a{k}"><inertial><mass value="0.3"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.06"/><geometry><cylinder radius="0.015" length="0.12"/></geometry></collision></link>
  <link name="b{k}"><inertial><mass value="0.2"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.06"/><geometry><cylinder radius="0.012" length="0.12"/></geometry></collision>
    <collision><origin xyz="0 0 -0.12"/><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="h{k}" type="revolute"><parent link="base"/><child link="a{k}"/><origin xyz="{x} {y} -0.03"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="8" velocity="20"/></joint>
  <joint name="k{k}" type="revolute"><parent link="a{k}"/><child link="b{k}"/><origin xyz="0 0 -0.12"/>
    <axis xyz="0 1 0"/><limit lower="-2.4" upper="0.1" effort="8" velocity="20"/></joint>
"""


def urdf() -> str:
    mounts = [(0.13, 0.08), (0.13, -0.08), (-0.13, 0.08), (-0.13, -0.08)]
    return URDF.format(legs="".join(_URDF_LEG.format(k=k, x=x, y=y) for k, (x, y) in enumerate(mounts)))


NOT_LEGGED = """
<mujoco><worldbody><body name="arm"><joint axis="0 0 1"/><geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
</body></worldbody></mujoco>
"""

ONE_LEG = """
<mujoco><worldbody><body pos="0 0 0.3"><freejoint/><geom type="box" size="0.1 0.05 0.03"/>
  <body><joint axis="0 1 0"/><geom type="capsule" fromto="0 0 0 0 0 -0.25" size="0.01"/></body>
</body></worldbody></mujoco>
"""

# An insect-like toy in the MuJoCo Ant's manner: a light ball on four diagonal legs whose hips only turn
# about the vertical, with ankles that can only lift from the reference pose their range clips to (the
# pose sits on the limit the lift runs into), heavy rotors (armature 1) and torque motors.
_ANT_LEG = """
      <body pos="0 0 0">
        <geom type="capsule" fromto="0 0 0 {x} {y} 0" size="0.06"/>
        <body pos="{x} {y} 0">
          <joint name="n{k}" axis="0 0 1" range="-0.52 0.52"/>
          <geom type="capsule" fromto="0 0 0 {x} {y} 0" size="0.06"/>
          <body pos="{x} {y} 0">
            <joint name="m{k}" axis="{ax} {ay} 0" range="{lo} {hi}"/>
            <geom type="capsule" fromto="0 0 0 {fx} {fy} 0" size="0.06"/>
          </body>
        </body>
      </body>"""


def ant() -> str:
    legs, acts = [], []
    for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        lo, hi = (0.52, 1.22) if k % 2 == 0 else (-1.22, -0.52)
        ax, ay = (-sy, sx) if k % 2 == 0 else (sy, -sx)
        legs.append(
            _ANT_LEG.format(k=k, x=0.2 * sx, y=0.2 * sy, fx=0.4 * sx, fy=0.4 * sy, ax=ax, ay=ay, lo=lo, hi=hi)
        )
        acts += [
            f'<motor joint="n{k}" gear="150" ctrlrange="-1 1"/>',
            f'<motor joint="m{k}" gear="150" ctrlrange="-1 1"/>',
        ]
    return f"""
<mujoco model="insect">
  <compiler angle="radian"/>
  <default><joint armature="1" damping="1" limited="true"/><geom density="5.0"/></default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.05"/>
    <body name="t" pos="0 0 0.75">
      <freejoint/>
      <geom type="sphere" size="0.25"/>
      {"".join(legs)}
    </body>
  </worldbody>
  <actuator>{"".join(acts)}</actuator>
</mujoco>
"""
