"""A planar :class:`search.dynamics.arm.Arm` written as URDF text, for tests of the URDF path.

The chain is the one ``SpatialArm.from_planar`` builds: every joint turns about z, joint i + 1
sits at (l_i, 0, 0) in link i's frame, link i's centre of mass at (c_i, 0, 0) with the inertia
diag(0, I_i, I_i) about it, and a massless ``tip`` link fixed at (l_J, 0, 0). Joints with
position limits are ``revolute``, the others ``continuous``; ``<limit>`` carries the effort
limit (0: none) and the velocity limit (0: none). Payload and gravity are not in a URDF: give
them to ``load_urdf``.
"""
from __future__ import annotations

import math


def _number(value: float) -> str:
    """A float as text that reads back to the same double (repr)."""
    return repr(float(value))


def planar_urdf(arm, name: str = "planar") -> str:
    """The URDF text of the planar ``arm`` (module docstring)."""
    lengths, masses, coms, inertias = arm.link_parameters()
    velocity = getattr(arm, "velocity_limits", None)
    lines = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base"/>']
    for i in range(arm.n_joints):
        limits = arm.joint_limits[i] if arm.joint_limits is not None else None
        bounded = limits is not None and all(map(math.isfinite, limits))
        effort = arm.torque_limits[i] if arm.torque_limits is not None else 0.0
        speed = velocity[i] if velocity is not None else 0.0
        effort = 0.0 if math.isinf(effort) else effort
        speed = 0.0 if math.isinf(speed) else speed
        parent = "base" if i == 0 else f"link{i}"
        offset = 0.0 if i == 0 else lengths[i - 1]
        lines += [
            f'  <joint name="joint{i + 1}" type="{"revolute" if bounded else "continuous"}">',
            f'    <parent link="{parent}"/>', f'    <child link="link{i + 1}"/>',
            f'    <origin xyz="{_number(offset)} 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            (f'    <limit lower="{_number(limits[0])}" upper="{_number(limits[1])}" '
             if bounded else '    <limit ')
            + f'effort="{_number(effort)}" velocity="{_number(speed)}"/>',
            '  </joint>',
            f'  <link name="link{i + 1}">', '    <inertial>',
            f'      <origin xyz="{_number(coms[i])} 0 0" rpy="0 0 0"/>',
            f'      <mass value="{_number(masses[i])}"/>',
            f'      <inertia ixx="0" ixy="0" ixz="0" iyy="{_number(inertias[i])}" iyz="0" '
            f'izz="{_number(inertias[i])}"/>',
            '    </inertial>', '  </link>']
    lines += ['  <joint name="tip_joint" type="fixed">',
              f'    <parent link="link{arm.n_joints}"/>', '    <child link="tip"/>',
              f'    <origin xyz="{_number(lengths[-1])} 0 0" rpy="0 0 0"/>', '  </joint>',
              '  <link name="tip"/>', '</robot>']
    return "\n".join(lines) + "\n"
