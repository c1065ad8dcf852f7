"""A spatial arm from a URDF file: the serial chain of revolute joints from a base to a tip link.

:func:`load_urdf` reads the file with pinocchio (the optional extra ``pip install -e
'.[urdf]'``) and returns a :class:`search.dynamics.spatial.SpatialArm`:

* the chain runs from ``base_link`` (default: the file's root link) to ``tip_link`` (default:
  the one leaf link below a moving joint; with several, the error lists them). Its joints must
  be revolute or continuous (a continuous joint has no position limit);
* fixed joints are merged into the link they hang from (pinocchio's ``buildModelFromUrdf``
  does that); every joint off the chain (a gripper's fingers, the links past the tip) is
  locked at its neutral position (0) and what it carries merged into the chain link it hangs
  from, so the arm carries the whole robot's mass; what hangs above ``base_link`` is fixed to
  the world and does not count;
* frame F_0 is ``base_link``'s frame (``gravity`` is given in it), F_i the frame of joint i
  (its URDF ``<joint>`` origin), and the tip frame is ``tip_link``'s;
* limits from the ``<limit>`` elements, in rad, rad/s and Nm: a zero or missing limit is none
  (inf); a joint whose position limits are both 0 (or that is continuous) has none.

Anything that is not such a chain is a :class:`UrdfError` (a ValueError) of one line naming
the file and the element: a missing or unreadable file, a prismatic, floating or planar joint
in the chain, a tree that branches with no ``tip_link``, a chain link without mass (no
``<inertial>`` on it nor on any link fixed to it), an unknown ``base_link`` or ``tip_link``,
more than ``MAX_SPATIAL_JOINTS`` joints.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

#: Largest number of joints of a chain (``search.dynamics.spatial.MAX_SPATIAL_JOINTS``).
MAX_URDF_JOINTS = 7

#: A limit at least this large (pinocchio's stand-in for a missing one) is no limit.
_NO_LIMIT = 1e30

#: pinocchio's revolute joint models and the axis of the aligned ones, in the joint's frame.
_ALIGNED_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
                 "JointModelRZ": (0.0, 0.0, 1.0), "JointModelRUBX": (1.0, 0.0, 0.0),
                 "JointModelRUBY": (0.0, 1.0, 0.0), "JointModelRUBZ": (0.0, 0.0, 1.0)}
_UNALIGNED = ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned")

#: How many names an error lists at most.
_LISTED = 8


class UrdfError(ValueError):
    """A URDF file that does not describe a usable serial revolute chain.

    One line: ``FILE: ELEMENT: MESSAGE``, e.g. ``arm.urdf: joint 'slide': is prismatic; ...``.
    """

    def __init__(self, path: str | os.PathLike, element: str, message: str):
        self.path, self.element, self.message = str(path), element, message
        text = ": ".join(part for part in (str(path), element, message) if part)
        super().__init__(text.replace("\r", "\\r").replace("\n", "\\n"))


def _names(names) -> str:
    names = list(names)
    shown = ", ".join(repr(n) for n in names[:_LISTED])
    return shown + (f" (and {len(names) - _LISTED} more)" if len(names) > _LISTED else "")


def _import_pinocchio():
    try:
        import pinocchio
    except ImportError:
        raise ImportError("a URDF robot needs pinocchio: pip install -e '.[urdf]'") from None
    return pinocchio


def _read_xml(path: Path) -> tuple[dict[str, str], set[str], dict[str, str]]:
    """The file's joints (name -> type), links with an ``<inertial>``, and each link's joint
    to its parent (child link -> joint name), or a UrdfError naming what is wrong."""
    if not path.is_file():
        raise UrdfError(path, "", "no such file" if not path.exists() else "not a file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise UrdfError(path, "", f"not a readable URDF (XML: {error})") from None
    except OSError as error:
        raise UrdfError(path, "", f"cannot be read ({error.strerror or error})") from None
    if root.tag != "robot":
        raise UrdfError(path, f"<{root.tag}>", "not a URDF: the top element must be <robot>")
    joints, parent_joint = {}, {}
    for joint in root.iter("joint"):
        if joint.get("name") is None:
            continue                      # a <joint> inside <transmission>, not a joint
        joints[joint.get("name")] = joint.get("type", "")
        child = joint.find("child")
        if child is not None and child.get("link"):
            parent_joint[child.get("link")] = joint.get("name")
    links = {link.get("name") for link in root.findall("link")}
    if not links:
        raise UrdfError(path, "<robot>", "not a URDF robot: it has no <link>")
    with_inertial = {link.get("name") for link in root.findall("link")
                     if link.find("inertial") is not None}
    return joints, with_inertial, parent_joint


def load_urdf(path: str | os.PathLike, base_link: str | None = None,
              tip_link: str | None = None, gravity=(0.0, 0.0, -9.81),
              payload_mass: float = 0.0, payload_inertia: float = 0.0,
              name: str | None = None):
    """The serial chain of a URDF file from ``base_link`` to ``tip_link`` (module docstring).

    Args:
        path: the URDF file.
        base_link: the link fixed to the world, F_0; None: the file's root link.
        tip_link: the last link, whose frame is the tip's; None: the one leaf below a moving
            joint.
        gravity: (gx, gy, gz) in m/s^2 in the base link's frame.
        payload_mass: a point mass in kg at the tip frame's origin.
        payload_inertia: its inertia in kg m^2, isotropic about the tip's origin.
        name: the arm's label; None: the file's robot name.

    Returns:
        A :class:`search.dynamics.spatial.SpatialArm` with the file's position, velocity and
        effort limits and its joint names.

    Raises:
        UrdfError: one line naming the file and the element (module docstring).
        ImportError: when pinocchio is not installed (the message says how to install it).
    """
    path = Path(path)
    joint_types, with_inertial, parent_joint = _read_xml(path)
    pin = _import_pinocchio()
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as error:
        text = " ".join(str(error).split())
        raise UrdfError(path, "", f"not a readable URDF (pinocchio: {text[:200]})") from None
    frames = model.frames
    body_ids = {frame.name: i for i, frame in enumerate(frames) if frame.type == pin.BODY}

    def parent_body(body: int) -> int | None:
        """The body frame above ``body``, or None for the root."""
        frame = frames[body].parentFrame
        while frame != 0 and frames[frame].type != pin.BODY:
            frame = frames[frame].parentFrame
        return None if frame == 0 else frame

    parents = {body: parent_body(body) for body in body_ids.values()}
    roots = [b for b, p in parents.items() if p is None]
    moving = {body for body in body_ids.values()
              if frames[frames[body].parentFrame].type == pin.JOINT}

    def ancestors(body: int) -> list[int]:
        chain = [body]
        while parents[chain[-1]] is not None:
            chain.append(parents[chain[-1]])
        return chain

    def unknown(key: str, link: str, candidates) -> UrdfError:
        return UrdfError(path, f"{key} {link!r}", f"no such link; links: {_names(candidates)}")

    if base_link is None:
        base = roots[0]
    elif base_link not in body_ids:
        raise unknown("base_link", base_link, body_ids)
    else:
        base = body_ids[base_link]
    below_base = [b for b in body_ids.values() if base in ancestors(b)[1:]]
    if tip_link is None:
        children = {p for p in parents.values() if p is not None}
        leaves = [b for b in below_base if b not in children
                  and any(a in moving for a in ancestors(b)[:ancestors(b).index(base)])]
        if not leaves:
            raise UrdfError(path, f"link {frames[base].name!r}", "no moving joint below it")
        if len(leaves) > 1:
            raise UrdfError(path, "tip_link", f"the tree below {frames[base].name!r} branches: "
                            f"choose the tip link, one of {_names(frames[b].name for b in leaves)}")
        tip = leaves[0]
    elif tip_link not in body_ids:
        raise unknown("tip_link", tip_link, [frames[b].name for b in below_base] or body_ids)
    else:
        tip = body_ids[tip_link]
        if tip not in below_base:
            below = (f"links below it: {_names(frames[b].name for b in below_base)}"
                     if below_base else "no link is below it")
            raise UrdfError(path, f"tip_link {tip_link!r}", f"is not below base_link "
                            f"{frames[base].name!r}; {below}")
    path_bodies = ancestors(tip)
    path_bodies = path_bodies[:path_bodies.index(base)]        # tip .. the base's child
    chain_joints = [frames[frames[b].parentFrame].parentJoint for b in reversed(path_bodies)
                    if b in moving]
    # Every joint on the chain: its URDF type first (a floating or planar joint is refused by
    # name), then pinocchio's model of it.
    for body in reversed(path_bodies):
        joint = parent_joint.get(frames[body].name, frames[frames[body].parentFrame].name)
        kind = joint_types.get(joint, "")
        if kind in ("prismatic", "floating", "planar"):
            raise UrdfError(path, f"joint {joint!r}", f"is {kind}: the chain from "
                            f"{frames[base].name!r} to {frames[tip].name!r} may hold revolute, "
                            f"continuous and fixed joints only")
    for index in chain_joints:
        shortname = model.joints[index].shortname()
        if shortname not in _ALIGNED_AXES and shortname not in _UNALIGNED:
            raise UrdfError(path, f"joint {model.names[index]!r}", f"is a {shortname} in "
                            f"pinocchio: the chain may hold revolute and continuous joints only")
    if not chain_joints:
        raise UrdfError(path, f"tip_link {frames[tip].name!r}", f"no revolute joint between "
                        f"{frames[base].name!r} and it")
    if len(chain_joints) > MAX_URDF_JOINTS:
        raise UrdfError(path, f"tip_link {frames[tip].name!r}", f"the chain from "
                        f"{frames[base].name!r} has {len(chain_joints)} joints: at most "
                        f"{MAX_URDF_JOINTS}")
    limits = _limits(model, chain_joints)
    names = [model.names[i] for i in chain_joints]
    shortnames = [model.joints[i].shortname() for i in chain_joints]
    axes_unaligned = {i: _joint_axis(model, i, pin) for i in chain_joints
                      if model.joints[i].shortname() in _UNALIGNED}

    # Lock every joint off the chain at its neutral position: what they carry merges into the
    # chain link they hang from, and the reduced model is the chain alone.
    locked = [i for i in range(1, model.njoints) if i not in chain_joints]
    reduced = pin.buildReducedModel(model, locked, pin.neutral(model)) if locked else model
    if reduced.njoints - 1 != len(chain_joints) or any(
            reduced.parents[j] != j - 1 for j in range(1, reduced.njoints)):
        raise UrdfError(path, "", "pinocchio's reduced model is not the chain")  # pragma: no cover
    base_frame = reduced.getFrameId(frames[base].name, pin.BODY)
    tip_frame = reduced.getFrameId(frames[tip].name, pin.BODY)
    base_placement = reduced.frames[base_frame].placement
    if reduced.frames[base_frame].parentJoint != 0 or \
            reduced.frames[tip_frame].parentJoint != len(chain_joints):
        raise UrdfError(path, "", "pinocchio's frames do not match the chain")  # pragma: no cover
    rotations, translations, axes, masses, coms, inertias = [], [], [], [], [], []
    for j, (index, shortname) in enumerate(zip(chain_joints, shortnames), start=1):
        placement = reduced.jointPlacements[j]
        if j == 1:
            placement = base_placement.inverse() * placement
        rotations.append(np.array(placement.rotation))
        translations.append(np.array(placement.translation))
        axes.append(np.array(_ALIGNED_AXES[shortname]) if shortname in _ALIGNED_AXES
                    else axes_unaligned[index] / np.linalg.norm(axes_unaligned[index]))
        inertia = reduced.inertias[j]
        if not inertia.mass > 0:
            link = _moved_link(frames, path_bodies, moving, j)
            missing = link not in with_inertial
            raise UrdfError(path, f"link {link!r}", (
                f"has no <inertial>, nor any link fixed to it: joint {names[j - 1]!r} moves "
                f"no mass" if missing else f"has no mass (moved by joint {names[j - 1]!r})"))
        masses.append(float(inertia.mass))
        coms.append(np.array(inertia.lever))
        inertias.append(np.array(inertia.inertia))
    tip_placement = reduced.frames[tip_frame].placement
    from search.dynamics.spatial import SpatialArm
    try:
        return SpatialArm(
            rotations=rotations, translations=translations, axes=axes, masses=masses,
            coms=coms, inertias=inertias, tip_rotation=np.array(tip_placement.rotation),
            tip_translation=np.array(tip_placement.translation), payload_mass=payload_mass,
            payload_inertia=payload_inertia, gravity=tuple(float(g) for g in gravity),
            joint_limits=limits["position"], velocity_limits=limits["velocity"],
            torque_limits=limits["effort"], joint_names=tuple(names),
            name=model.name if name is None else name)
    except ValueError as error:   # e.g. an inertia tensor that is not positive semi-definite
        raise UrdfError(path, "", str(error)) from None


def _joint_axis(model, index: int, pin) -> np.ndarray:
    """The axis of an unaligned revolute joint in its frame: the angular part of its motion
    subspace (pinocchio binds ``axis`` for some of these joint models only)."""
    joint = model.joints[index]
    data = joint.createData()
    joint.calc(data, pin.neutral(model)[joint.idx_q:joint.idx_q + joint.nq])
    return np.array(data.S, dtype=float).reshape(6)[3:]


def _moved_link(frames, path_bodies: list[int], moving: set[int], joint: int) -> str:
    """The name of the link joint ``joint`` (1-based along the chain) moves."""
    moved = [b for b in reversed(path_bodies) if b in moving]
    return frames[moved[joint - 1]].name


def _limits(model, chain_joints: list[int]) -> dict[str, tuple | None]:
    """Position (J, 2) rad, velocity (J,) rad/s and effort (J,) Nm limits of the chain's
    joints; a missing or zero one is inf, and a kind none of the joints limits is None."""
    position, velocity, effort = [], [], []
    for index in chain_joints:
        joint = model.joints[index]
        low = high = math.inf
        if joint.nq == 1:          # a continuous joint (nq 2: cos, sin) has no position limit
            low = float(model.lowerPositionLimit[joint.idx_q])
            high = float(model.upperPositionLimit[joint.idx_q])
        if not (math.isfinite(low) and math.isfinite(high)) or (low == 0 and high == 0) \
                or abs(low) >= _NO_LIMIT or abs(high) >= _NO_LIMIT or not low < high:
            low, high = -math.inf, math.inf
        position.append((low, high))
        v = float(model.velocityLimit[joint.idx_v])
        velocity.append(v if 0 < v < _NO_LIMIT else math.inf)
        e = float(model.effortLimit[joint.idx_v])
        effort.append(e if 0 < e < _NO_LIMIT else math.inf)

    def given(values, none):
        return None if all(v == none for v in values) else tuple(values)

    return {"position": given(position, (-math.inf, math.inf)),
            "velocity": given(velocity, math.inf), "effort": given(effort, math.inf)}
