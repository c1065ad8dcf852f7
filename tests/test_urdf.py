"""Issue 21: robots from URDF files (search.dynamics.urdf), their limits and their configs.

The oracle is pinocchio's own model of the same file: masses, limits and the forward kinematics
(where the joints and the tip are for random angles) of the shipped UR5 and Panda; a planar arm
written as a URDF (tests/planar_urdf.py) loads into exactly ``SpatialArm.from_planar``'s arm.
"""
from __future__ import annotations

import dataclasses
import math
import sys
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


# -- robot: {urdf: ...} in a config, through `search run`

import yaml  # noqa: E402

import search  # noqa: E402
from search.algorithms import ALGORITHMS  # noqa: E402
from search.config import ConfigError, load_config, load_robot  # noqa: E402
from search.config.build import build_problem  # noqa: E402
from search.dynamics import bound  # noqa: E402
from search.dynamics.task import Task  # noqa: E402
from search.problem.problem import Problem  # noqa: E402
from search.trajectories import spline  # noqa: E402
from search.trajectories.via_points import MultiSegment  # noqa: E402

from conftest import assert_refusal, cli, run_cli  # noqa: E402

#: A short UR5 task: shoulder and elbow move, with gravity, in 1 s.
UR5_TASK = {"start_deg": [0, -90, 90, -90, -90, 0], "end_deg": [60, -70, 70, -90, -90, 0],
            "duration": 1.0, "steps": 100}


def ur5_config(tmp_path: Path, robot: dict | None = None, **sections) -> Path:
    """A small UR5 search config in ``tmp_path`` (the URDF named relative to it)."""
    (tmp_path / "ur5.urdf").write_bytes(UR5.read_bytes())
    data = {"robot": {"urdf": "ur5.urdf", "tip_link": "tool0", **(robot or {})},
            "task": dict(UR5_TASK),
            "family": {"name": "multisegment", "via_points": 1, "blend_fractions": [0.1, 0.5]},
            "algorithm": {"name": "ga", "population": 8, "generations": 1,
                          "hypervolume_reference": [1000.0, 1000.0]},
            "plots": False, **sections}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_urdf_robot_runs_and_its_saved_config_finds_the_file(tmp_path):
    """The path is relative to the config; the run's saved config holds it absolute, so the
    results folder reads back; the limits of the file are the problem's constraints."""
    path = ur5_config(tmp_path)
    config, resolved = load_config(path)
    assert resolved["robot"]["urdf"] == str((tmp_path / "ur5.urdf").resolve())
    arm = config.robot_model()
    assert isinstance(arm, SpatialArm) and config.n_joints == 6
    assert arm.torque_limits == (150.0,) * 3 + (28.0,) * 3
    problem = build_problem(config, threads=1)
    assert problem.velocity_limits.tolist() == [3.15] * 3 + [3.2] * 3
    result = search.run(config, tmp_path / "out", progress=False, plots=False)
    assert len(result.front_objectives) and np.isfinite(result.summary["best_work"])
    saved = yaml.safe_load((tmp_path / "out" / "config.yaml").read_text())
    assert saved["robot"]["urdf"] == str((tmp_path / "ur5.urdf").resolve())
    # W >= the net work |V(end) - V(start)| (gravity): a floor every motion respects.
    assert result.summary["best_work"] >= bound.potential_energy_change(arm,
                                                                        config.task_model())


def test_the_limit_switches_and_a_robot_file(tmp_path):
    path = ur5_config(tmp_path, {"joint_limits": False, "velocity_limits": False,
                                 "torque_limits": False, "gravity": [0.0, 0.0, 0.0],
                                 "payload_mass": 0.5, "name": "bare"})
    arm = load_config(path)[0].robot_model()
    assert arm.joint_limits is None and arm.velocity_limits is None and arm.torque_limits is None
    assert not arm.has_gravity and arm.payload_mass == 0.5 and arm.name == "bare"
    # A robot YAML naming the URDF relative to itself, in another folder.
    robots = tmp_path / "robots"
    robots.mkdir()
    (robots / "arm.urdf").write_bytes(UR5.read_bytes())
    (robots / "ur5.yaml").write_text("urdf: arm.urdf\ntip_link: tool0\n")
    assert load_robot(robots / "ur5.yaml").n_joints == 6
    config, _ = load_config(ur5_config(tmp_path), [("robot", str(robots / "ur5.yaml"))])
    assert config.robot.urdf == str((robots / "arm.urdf").resolve())


@pytest.mark.parametrize("case", ["prismatic", "branching", "missing file", "no inertial",
                                  "floating", "unknown tip"])
def test_a_bad_urdf_ends_search_run_in_one_line(case, tmp_path, capsys):
    """Exit 2, one line naming the config file, robot.urdf, the URDF file and the element."""
    text, keywords, words = BAD[case]
    if text is not None:
        (tmp_path / "arm.urdf").write_text(text)
    robot = {"urdf": "arm.urdf", **keywords}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump({"robot": robot, "task": {
        "start_deg": [0, 0], "end_deg": [10, 10], "duration": 1.0, "steps": 100}}))
    status, _, err = cli(capsys, "run", path, "--out", tmp_path / "out")
    assert_refusal(status, err, "run.yaml", "robot.urdf", "arm.urdf", *words)
    assert not (tmp_path / "out").exists()


def test_a_bad_urdf_is_exit_2_without_traceback_in_a_process(tmp_path):
    (tmp_path / "arm.urdf").write_text(BAD["prismatic"][0])
    path = tmp_path / "run.yaml"
    path.write_text("robot: {urdf: arm.urdf}\n")
    result = run_cli("run", path, "--out", tmp_path / "out")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "robot.urdf" in result.stderr and "joint 'j2'" in result.stderr


@pytest.mark.parametrize("robot, overrides, words", [
    ({"masses": [1.0] * 6}, [], ["robot.masses", "planar", "remove masses"]),
    ({"joint_limits_deg": [[0, 1]] * 6}, [], ["robot.joint_limits_deg", "planar"]),
    ({}, [("task.start_deg", [0, -90, 200, -90, -90, 0])],
     ["task.start_deg[2]", "joint 3 (elbow_joint)", "[-180, 180]"]),
    ({"gravity": [0, 0]}, [], ["robot.gravity", "3 values, got 2"]),
])
def test_what_a_urdf_robot_config_refuses(tmp_path, robot, overrides, words):
    with pytest.raises(ConfigError) as caught:
        load_config(ur5_config(tmp_path, robot), overrides)
    message = str(caught.value)
    assert "\n" not in message and "run.yaml" in message
    for word in words:
        assert word in message, (word, message)


def test_without_pinocchio_a_urdf_robot_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)     # import pinocchio: ImportError
    with pytest.raises(ConfigError) as caught:
        load_config(ur5_config(tmp_path))
    assert "robot.urdf" in str(caught.value) and "pip install -e '.[urdf]'" in str(caught.value)


def test_switched_off_limits_are_not_checked(tmp_path):
    """The posture past the file's limit loads once robot.joint_limits is false; slp loads once
    robot.velocity_limits is false."""
    outside = [("task.start_deg", [0, -90, 200, -90, -90, 0])]
    load_config(ur5_config(tmp_path, {"joint_limits": False}), outside)
    slp = [("algorithm", {"name": "slp", "hypervolume_reference": [1000.0, 1000.0]})]
    load_config(ur5_config(tmp_path, {"velocity_limits": False}), slp)


# -- planar arms as URDF files: the same objectives as the planar path

@pytest.fixture(scope="module")
def planar_as_urdf(tmp_path_factory):
    """name -> the PLANAR arm of that name, written as a URDF and loaded (one arm per name, so
    its compiled kernels are made once)."""
    folder = tmp_path_factory.mktemp("planar")
    arms = {}
    for name, arm in PLANAR.items():
        path = folder / f"{name}.urdf"
        path.write_text(planar_urdf(arm))
        arms[name] = load_urdf(path, gravity=(0.0, -arm.gravity, 0.0),
                               payload_mass=arm.payload_mass,
                               payload_inertia=arm.payload_inertia, name=arm.name)
    return arms


@pytest.mark.parametrize("name, family", [("paper", "multisegment"), ("limited", "multisegment"),
                                          ("limited", "spline")])
def test_a_planar_arm_as_urdf_gives_the_planar_objectives(name, family, planar_as_urdf):
    """Work, peaks and the violation of random genomes, to 1e-12 relative: the paper's arm
    (the planar closed form) and one with limits, gravity and a payload (planar recursive
    Newton-Euler), on a via-point family (forward differences) and an analytic one."""
    arm, spatial = PLANAR[name], planar_as_urdf[name]
    start = (0.3, 0.5, -0.4)[:arm.n_joints]
    task = Task(start=start, end=tuple(-s for s in start), duration=1.0, steps=200)
    shape = (MultiSegment(via_points=2, blend_bounds=(0.05, 0.5)) if family == "multisegment"
             else spline.ViaSpline(via_points=2))
    planar_problem = Problem(robot=arm, task=task, family=shape, threads=1)
    spatial_problem = Problem(robot=spatial, task=task, family=shape, threads=1)
    genomes = np.random.default_rng(5).uniform(*planar_problem.bounds(),
                                               (12, planar_problem.n_genes))
    ours, theirs = spatial_problem.evaluate(genomes), planar_problem.evaluate(genomes)
    np.testing.assert_allclose(ours.evaluation.work, theirs.evaluation.work, rtol=1e-12)
    np.testing.assert_allclose(ours.evaluation.peak_torque, theirs.evaluation.peak_torque,
                               rtol=1e-12)
    np.testing.assert_allclose(ours.violation, theirs.violation, rtol=1e-12, atol=1e-12)
    assert (theirs.violation > 0).any() == (name == "limited")


# -- velocity limits

def _two_link(**limits) -> Arm:
    return Arm(masses=(1.0, 0.5), lengths=(0.3, 0.2), **limits)


def test_the_velocity_excess_of_a_linear_motion_is_exact():
    """The linear technique cruises at d_i / (T - b): with limits 0.1 and 0.05 rad/s below its
    speeds (forward differences of straight segments are exact), the violation is 0.15 rad/s;
    at the speeds themselves, 0 (up to rounding)."""
    task = Task(start=(0.0, 1.0), end=(1.0, 0.2), duration=2.0, steps=200)
    family = MultiSegment(via_points=0, blend_duration=0.4)
    speed = np.abs(np.array([1.0, -0.8])) / (2.0 - 0.4)
    genome = family.straight_line_genome(2)[None]
    tight = Problem(robot=_two_link(velocity_limits=tuple(speed - [0.1, 0.05])), task=task,
                    family=family)
    assert tight.evaluate(genome).violation[0] == pytest.approx(0.15, abs=1e-12)
    assert tight.evaluate(genome, refine=10).violation[0] == pytest.approx(0.15, abs=1e-12)
    exact = Problem(robot=_two_link(velocity_limits=tuple(speed * (1 + 1e-12))), task=task,
                    family=family)
    assert exact.evaluate(genome).violation[0] == 0
    one = Problem(robot=_two_link(velocity_limits=(speed[0] - 0.2, math.inf)), task=task,
                  family=family)
    assert one.evaluate(genome).violation[0] == pytest.approx(0.2, abs=1e-12)
    nodes = tight.node_values(genome)
    assert nodes.speed.shape == nodes.angle.shape
    assert np.abs(nodes.speed).max(axis=(0, 1)) == pytest.approx(speed, rel=1e-12)
    np.testing.assert_array_equal(nodes.speed_limits, speed - [0.1, 0.05])


def test_the_velocity_excess_of_an_analytic_family_uses_its_exact_speeds():
    """Spline genomes: the violation is sum_i max(0, max_k |qd_i(t_k)| - v_i) of the family's
    exact speeds at the grid's samples; some genomes are within the limits, some not."""
    task = Task(start=(0.0, 1.0), end=(1.0, 0.2), duration=1.0, steps=100)
    family = spline.ViaSpline(via_points=2)
    free = Problem(robot=_two_link(), task=task, family=family)
    genomes = np.random.default_rng(8).uniform(*free.bounds(), (40, free.n_genes))
    _, qd, _ = family.states(genomes, task.times, task)
    limits = np.median(np.abs(qd).max(axis=1), axis=0)
    problem = Problem(robot=_two_link(velocity_limits=tuple(limits)), task=task, family=family)
    expected = np.maximum(np.abs(qd).max(axis=1) - limits, 0).sum(axis=1)
    assert 0 < (expected == 0).sum() < len(expected)
    np.testing.assert_allclose(problem.evaluate(genomes).violation, expected, rtol=1e-13,
                               atol=0)


def velocity_config(tmp_path: Path, name: str, limit: float) -> Path:
    """A 2-link search with the velocity limit ``limit`` times the straight line's mean speed
    d_i / T on each joint."""
    start, end, duration = [-30.0, 100.0], [60.0, 20.0], 1.0
    mean = np.abs(np.radians(np.subtract(end, start))) / duration
    data = {"robot": {"masses": [1.0, 0.5], "lengths": [0.3, 0.2], "name": "fast",
                      "velocity_limits": [float(v) for v in limit * mean]},
            "task": {"start_deg": start, "end_deg": end, "duration": duration, "steps": 100},
            "family": {"name": "multisegment", "via_points": 2, "blend_bounds": [0.1, 0.5]},
            "algorithm": {"name": name, "hypervolume_reference": [10.0, 10.0]},
            "plots": False}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


BUDGET = [("algorithm.population", 16), ("algorithm.generations", 6),
          ("algorithm.evaluations", 200), ("algorithm.batch_size", 40)]


def test_a_velocity_limit_no_motion_meets_is_reported(tmp_path):
    """Below the mean speed d / T no motion of the task is feasible: every genome evaluated
    is counted infeasible, and the run has no front."""
    config, _ = load_config(velocity_config(tmp_path, "ga", 0.9), shared=BUDGET)
    result = search.run(config, tmp_path / "out", progress=False, plots=False)
    evaluations = np.diff(np.concatenate([[0], result.convergence["evaluations"]]))
    np.testing.assert_array_equal(result.convergence["infeasible"], evaluations)
    assert len(result.front_objectives) == 0


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_every_algorithm_keeps_to_a_loose_velocity_limit(tmp_path, name):
    """At 2.5 x the mean speed some genomes are too fast (the limit bites), and every reported
    motion keeps to it at every sample; an algorithm that does not model velocity limits is
    refused by the loader instead."""
    path = velocity_config(tmp_path, name, 2.5)
    entry = ALGORITHMS[name]
    if entry.needs_nodes and "velocity" not in entry.modelled_limits:
        with pytest.raises(ConfigError, match="robot.velocity_limits"):
            load_config(path, shared=BUDGET)
        return
    config, _ = load_config(path, shared=BUDGET)
    result = search.run(config, tmp_path / name, progress=False, plots=False)
    assert result.convergence["infeasible"].sum() > 0 or entry.needs_nodes
    assert result.best_genome is not None and len(result.front_genomes)
    problem = build_problem(config)
    q = problem.trajectories(np.vstack([result.best_genome, result.front_genomes]))
    speeds = np.abs(np.diff(q, axis=1)).max(axis=1) / problem.task.dt
    assert (speeds <= problem.velocity_limits).all()


# -- search bound on spatial arms

def test_the_bound_of_a_planar_arm_as_a_spatial_arm_is_the_same():
    """No gravity: the same mass matrix, so the same geodesic and d^2 / T^2; with gravity, the
    same net work."""
    arm = Arm(masses=(1.0, 0.5), lengths=(0.3, 0.2), payload_mass=0.1, name="two")
    task = Task(start=(-0.5, 1.8), end=(1.0, 0.3), duration=1.0, steps=10)
    planar, spatial = (bound.work_lower_bound(a, task) for a in
                       (arm, SpatialArm.from_planar(arm)))
    assert spatial.bound == pytest.approx(planar.bound, rel=1e-9)
    heavy = dataclasses.replace(arm, gravity=9.81)
    summary = bound.bound_summary(SpatialArm.from_planar(heavy), task)
    assert summary["kind"] == bound.NET_WORK_FLOOR
    assert summary["bound_J"] == pytest.approx(bound.potential_energy_change(heavy, task),
                                               rel=1e-12)
    assert "9.81 m/s^2" in summary["note"]
    with pytest.raises(bound.BoundNotApplicable, match=r"robot.gravity \[0, 0, 0\]"):
        bound.work_lower_bound(SpatialArm.from_planar(heavy), task)


def test_the_net_work_floor_of_the_ur5_is_pinocchios_potential_energy_change(capsys, tmp_path):
    arm = load_urdf(UR5, tip_link="tool0", payload_mass=1.0)
    task = Task(start=tuple(np.radians(UR5_TASK["start_deg"])),
                end=tuple(np.radians(UR5_TASK["end_deg"])), duration=1.0, steps=10)
    model = pin.buildModelFromUrdf(str(UR5))
    # The payload: a point mass at tool0's origin, on the last joint.
    tool = model.frames[model.getFrameId("tool0")]
    model.appendBodyToJoint(tool.parentJoint, pin.Inertia(1.0, tool.placement.translation,
                                                          np.zeros((3, 3))), pin.SE3.Identity())
    data = model.createData()
    energies = [pin.computePotentialEnergy(model, data, np.array(q))
                for q in (task.start, task.end)]
    assert bound.potential_energy_change(arm, task) == pytest.approx(
        abs(energies[1] - energies[0]), rel=1e-10)
    status, out, err = cli(capsys, "bound", ur5_config(tmp_path, {"payload_mass": 1.0}))
    assert status == 0 and "net work" in err
    assert yaml.safe_load(out)["bound_J"] == pytest.approx(abs(energies[1] - energies[0]),
                                                           rel=1e-10)


def test_the_readmes_urdf_example_loads():
    """The README's `robot: {urdf: ...}` block, as a config beside configs/robots."""
    import re
    text = (ROOT / "README.md").read_text()
    section = text[text.index("### Arms from URDF files"):]
    block = re.search(r"```yaml\n(.*?)```", section, re.S).group(1)
    config, _ = load_config(ROOT / "configs" / "readme_urdf.yaml", text=block)
    arm = config.robot_model()
    assert arm.n_joints == 6 and arm.payload_mass == 0.5 and arm.gravity == (0.0, 0.0, -9.81)


def test_the_report_describes_a_urdf_arm(tmp_path):
    from search.figures.report import _arm_text
    config, _ = load_config(ur5_config(tmp_path, {"payload_mass": 0.5, "torque_limits": False}))
    # the torque limits are switched off, so the description leaves them out
    assert _arm_text(config) == (
        "ur5, 6 joints in 3-D (from `ur5.urdf`); joints `shoulder_pan_joint`, "
        "`shoulder_lift_joint`, `elbow_joint`, `wrist_1_joint`, `wrist_2_joint`, "
        "`wrist_3_joint`; gravity (0, 0, -9.81) m/s²; payload 0.5 kg; joint limits [-360, 360], "
        "[-360, 360], [-180, 180], [-360, 360], [-360, 360], [-360, 360] deg; speed limits "
        "180.5, 180.5, 180.5, 183.3, 183.3, 183.3 deg/s")
