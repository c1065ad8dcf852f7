"""Issue 21: robots from URDF files (search.dynamics.urdf), their limits and their configs.

The oracle is pinocchio's own model of the same file: masses, limits and the forward kinematics
(where the joints and the tip are for random angles) of the shipped UR5 and Panda; a planar arm
written as a URDF (tests/planar_urdf.py) loads into exactly ``SpatialArm.from_planar``'s arm.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from search.dynamics.arm import Arm  # noqa: E402
from search.dynamics.spatial import SpatialArm  # noqa: E402
from search.dynamics.urdf import UrdfError, load_urdf  # noqa: E402

from conftest import ROOT  # noqa: E402
from planar_urdf import planar_urdf  # noqa: E402

ROBOTS = ROOT / "configs" / "robots"
UR5, PANDA = ROBOTS / "ur5.urdf", ROBOTS / "panda.urdf"
#: example-robot-data's originals of the shipped files (installed with pin), when present.
ORIGINALS = {UR5: "ur_description/urdf/ur5_robot.urdf",
             PANDA: "panda_description/urdf/panda.urdf"}


def _original(shipped: Path) -> Path | None:
    prefix = Path(pin.__file__).resolve().parents[3] / "cmeel.prefix"
    for root in (prefix, *Path(pin.__file__).resolve().parents):
        candidate = root / "share" / "example-robot-data" / "robots" / ORIGINALS[shipped]
        if candidate.is_file():
            return candidate
    return None


def _pinocchio_origins(model, q_chain: np.ndarray, chain: list[str], tip: str) -> np.ndarray:
    """pinocchio's world positions of the chain's joints and the tip, (J + 1, 3), the other
    joints at their neutral positions."""
    q = pin.neutral(model)
    for name, angle in zip(chain, q_chain):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:
            q[joint.idx_q:joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            q[joint.idx_q] = angle
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    joints = [data.oMi[model.getJointId(name)].translation for name in chain]
    return np.array(joints + [data.oMf[model.getFrameId(tip)].translation])


@pytest.mark.parametrize("path, tip, n_joints", [(UR5, "tool0", 6), (PANDA, "panda_hand_tcp", 7)])
def test_a_real_arm_loads_as_pinocchio_reads_it(path, tip, n_joints):
    """Joint count and names, the moved mass, the limits and where every joint and the tip are
    for random angles: as pinocchio's model of the file says."""
    arm = load_urdf(path, tip_link=tip)
    model = pin.buildModelFromUrdf(str(path))
    chain = [n for n in model.names[1:] if model.joints[model.getJointId(n)].shortname()
             .startswith("JointModelR")]
    assert arm.n_joints == n_joints == len(chain) and arm.joint_names == tuple(chain)
    # Everything below the base moves with the chain (a gripper's fingers locked on the last
    # link): the arm's mass is every joint's body mass in pinocchio's model.
    assert sum(arm.masses) == pytest.approx(sum(i.mass for i in model.inertias[1:]), rel=1e-12)
    index = [model.getJointId(n) for n in chain]
    assert arm.masses[:-1] == pytest.approx([model.inertias[i].mass for i in index[:-1]],
                                            rel=1e-12)
    low = [model.lowerPositionLimit[model.joints[i].idx_q] for i in index]
    high = [model.upperPositionLimit[model.joints[i].idx_q] for i in index]
    assert np.array(arm.joint_limits) == pytest.approx(np.array([low, high]).T, rel=1e-15)
    assert arm.velocity_limits == pytest.approx([model.velocityLimit[model.joints[i].idx_v]
                                                 for i in index], rel=1e-15)
    assert arm.torque_limits == pytest.approx([model.effortLimit[model.joints[i].idx_v]
                                               for i in index], rel=1e-15)
    assert arm.gravity == (0.0, 0.0, -9.81) and arm.name == model.name
    rng = np.random.default_rng(3)
    for q in rng.uniform(-math.pi, math.pi, (5, n_joints)):
        expected = _pinocchio_origins(model, q, chain, tip)
        assert arm.frame_origins(q)[1:] == pytest.approx(expected, abs=1e-12)


def test_a_base_link_inside_the_tree_is_the_world_frame():
    """base_link = the UR5's shoulder_link: 5 joints, positions in that link's frame (pinocchio's
    world positions moved into it, the first joint held at 0)."""
    arm = load_urdf(UR5, base_link="shoulder_link", tip_link="tool0")
    model = pin.buildModelFromUrdf(str(UR5))
    chain = list(model.names[2:])
    assert arm.joint_names == tuple(chain)
    base = pin.SE3(np.eye(3), np.zeros(3))
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    base = data.oMf[model.getFrameId("shoulder_link")]
    q = np.array([0.3, -1.1, 0.7, 2.0, -0.4])
    world = _pinocchio_origins(model, q, chain, "tool0")
    expected = (base.rotation.T @ (world - base.translation).T).T
    assert arm.frame_origins(q)[1:] == pytest.approx(expected, abs=1e-12)
    assert sum(arm.masses) == pytest.approx(sum(i.mass for i in model.inertias[2:]), rel=1e-12)


@pytest.mark.parametrize("shipped", [UR5, PANDA], ids=["ur5", "panda"])
def test_the_shipped_files_are_the_originals_stripped(shipped):
    """configs/robots/*.urdf give pinocchio the same model as example-robot-data's originals:
    placements, inertias, frames and limits."""
    original = _original(shipped)
    if original is None:
        pytest.skip("example-robot-data's URDF files are not installed")
    ours, theirs = (pin.buildModelFromUrdf(str(p)) for p in (shipped, original))
    assert list(ours.names) == list(theirs.names)
    assert [f.name for f in ours.frames] == [f.name for f in theirs.frames]
    for a, b in zip(ours.jointPlacements, theirs.jointPlacements):
        assert np.array_equal(a.homogeneous, b.homogeneous)
    for a, b in zip(ours.inertias, theirs.inertias):
        assert np.array_equal(a.toDynamicParameters(), b.toDynamicParameters())
    for a, b in zip(ours.frames, theirs.frames):
        assert np.array_equal(a.placement.homogeneous, b.placement.homogeneous)
    for key in ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit"):
        assert np.array_equal(getattr(ours, key), getattr(theirs, key))


#: Planar arms as URDF files: limits of every kind (joint 2 continuous), a payload, gravity.
PLANAR = {
    "paper": Arm.paper(),
    "limited": Arm(lengths=(0.3, 0.25, 0.1), masses=(2.0, 1.5, 0.5),
                   com_offsets=(0.1, 0.12, -0.02), inertias=(0.01, 0.02, 0.003),
                   payload_mass=0.2, payload_inertia=0.001, gravity=9.81,
                   joint_limits=((-1.0, 1.0), (-math.inf, math.inf), (-2.0, 2.5)),
                   torque_limits=(10.0, math.inf, 3.0), name="limited"),
    "one_link": Arm(lengths=(0.5,), masses=(1.0,), gravity=9.81, name="one"),
}


@pytest.mark.parametrize("name", list(PLANAR))
def test_a_planar_arm_as_urdf_is_the_same_spatial_arm(name, tmp_path):
    """Every field of the loaded arm equals SpatialArm.from_planar's (to 1e-12; but the joint
    names, which only the file has)."""
    arm = PLANAR[name]
    path = tmp_path / "planar.urdf"
    path.write_text(planar_urdf(arm))
    loaded = load_urdf(path, gravity=(0.0, -arm.gravity, 0.0), payload_mass=arm.payload_mass,
                       payload_inertia=arm.payload_inertia, name=arm.name)
    expected = SpatialArm.from_planar(arm)
    assert loaded.joint_names == tuple(f"joint{i + 1}" for i in range(arm.n_joints))
    for field in dataclasses.fields(SpatialArm):
        got, want = getattr(loaded, field.name), getattr(expected, field.name)
        if field.name == "joint_names" or want is None or isinstance(want, str):
            assert field.name == "joint_names" or got == want, field.name
            continue
        assert np.array(got, dtype=float) == pytest.approx(np.array(want, dtype=float),
                                                           abs=1e-12), field.name


UNALIGNED = """<?xml version="1.0"?>
<robot name="skew">
  <link name="world"/>
  <joint name="a" type="continuous">
    <parent link="world"/><child link="l1"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0 0.6 0.8"/>
  </joint>
  <link name="l1"><inertial><mass value="1.5"/><origin xyz="0.05 0 0.1"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial></link>
  <joint name="b" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.4 0" rpy="1.0 0 0"/><axis xyz="1 1 0"/>
    <limit lower="-1.5" upper="2.0" effort="0" velocity="2.5"/>
  </joint>
  <link name="l2"><inertial><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="fixed_tool" type="fixed">
    <parent link="l2"/><child link="tool"/><origin xyz="0 0 0.25" rpy="0 0.4 0"/>
  </joint>
  <link name="tool"><inertial><mass value="0.25"/><origin xyz="0 0 0.05"/>
    <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
</robot>
"""


def test_unaligned_and_continuous_joints(tmp_path):
    """Axes in any direction, a continuous joint (pinocchio's nq = 2: no position limit), a
    zero effort limit (none), a fixed tool merged into the last link."""
    path = tmp_path / "skew.urdf"
    path.write_text(UNALIGNED)
    arm = load_urdf(path)
    assert arm.joint_limits == ((-math.inf, math.inf), (-1.5, 2.0))
    assert arm.velocity_limits == (math.inf, 2.5) and arm.torque_limits is None
    assert arm.masses == pytest.approx((1.5, 0.75), rel=1e-15)
    assert np.array(arm.axes) == pytest.approx(np.array([[0, 0.6, 0.8], [0.5**0.5, 0.5**0.5, 0]]),
                                               abs=1e-15)
    model = pin.buildModelFromUrdf(str(path))
    for q in ([0.0, 0.0], [0.7, -1.2], [-2.5, 1.9]):
        expected = _pinocchio_origins(model, np.array(q), ["a", "b"], "tool")
        assert arm.frame_origins(np.array(q))[1:] == pytest.approx(expected, abs=1e-12)
    # The merged tool: link 2's centre of mass between its own origin and the tool's.
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    assert np.array(arm.coms[1]) == pytest.approx(model.inertias[2].lever, abs=1e-15)
    assert np.linalg.norm(arm.coms[1]) > 0.05


def _chain(joint_type: str = "revolute", extra: str = "", inertial: bool = True) -> str:
    """A two-link URDF whose second joint has ``joint_type``; ``extra`` is added inside."""
    body = ('<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
            'iyz="0" izz="0.01"/></inertial>')
    limit = '<limit lower="-1" upper="1" effort="5" velocity="2"/>'
    return f"""<?xml version="1.0"?>
<robot name="bad">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/>{limit}</joint>
  <link name="l1">{body}</link>
  <joint name="j2" type="{joint_type}"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>{limit}</joint>
  <link name="l2">{body if inertial else ""}</link>
  {extra}
</robot>
"""


BRANCH = """<joint name="j3" type="revolute"><parent link="l1"/><child link="l3"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="2"/></joint>
  <link name="l3"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01"
    iyz="0" izz="0.01"/></inertial></link>"""

#: Broken URDF files: (text or None for a missing file, load_urdf's keywords, words the one
#: line must hold).
BAD = {
    "missing file": (None, {}, ["no such file"]),
    "not xml": ("<robot><link name='a'>", {}, ["not a readable URDF"]),
    "not a robot": ("<?xml version='1.0'?><sdf/>", {}, ["<sdf>", "<robot>"]),
    "prismatic": (_chain("prismatic"), {}, ["joint 'j2'", "prismatic"]),
    "floating": (_chain("floating"), {}, ["joint 'j2'", "floating"]),
    "planar": (_chain("planar"), {}, ["joint 'j2'", "planar"]),
    "branching": (_chain(extra=BRANCH), {}, ["tip_link", "branches", "'l2'", "'l3'"]),
    "no inertial": (_chain(inertial=False), {}, ["link 'l2'", "no <inertial>", "j2"]),
    "unknown tip": (_chain(), {"tip_link": "l9"}, ["tip_link 'l9'", "no such link", "'l2'"]),
    "unknown base": (_chain(), {"base_link": "b0"}, ["base_link 'b0'", "no such link",
                                                     "'base'"]),
    "tip above base": (_chain(), {"base_link": "l2", "tip_link": "l1"},
                       ["tip_link 'l1'", "not below"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_urdf_is_one_line_naming_the_file_and_the_element(case, tmp_path):
    text, keywords, words = BAD[case]
    path = tmp_path / "arm.urdf"
    if text is not None:
        path.write_text(text)
    with pytest.raises(UrdfError) as caught:
        load_urdf(path, **keywords)
    message = str(caught.value)
    assert "\n" not in message and message.startswith(str(path))
    for word in words:
        assert word in message, (word, message)
    assert isinstance(caught.value, ValueError)


def test_more_than_seven_joints_are_refused(tmp_path):
    joints = []
    for i in range(8):
        joints.append(f'<joint name="j{i}" type="continuous"><parent link="l{i}"/>'
                      f'<child link="l{i + 1}"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
                      f'</joint><link name="l{i + 1}"><inertial><mass value="1"/><inertia '
                      f'ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
                      f'</link>')
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="long"><link name="l0"/>{"".join(joints)}</robot>')
    with pytest.raises(UrdfError, match="8 joints: at most 7"):
        load_urdf(path)
    assert load_urdf(path, tip_link="l7").n_joints == 7
