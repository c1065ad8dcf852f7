"""Real arms for the spatial tests and the bench: UR5 and Panda from example-robot-data's URDF
files, read by pinocchio (the oracle), as :class:`search.dynamics.spatial.SpatialArm`."""
from __future__ import annotations

import sysconfig
from pathlib import Path

import numpy as np

from search.dynamics.spatial import SpatialArm

#: example-robot-data's robots, installed with pinocchio (pin) by the urdf extra.
ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
UR5 = ROBOTS / "ur_description/urdf/ur5_robot.urdf"
PANDA = ROBOTS / "panda_description/urdf/panda.urdf"


def pinocchio_model(path: Path, n_joints: int | None = None):
    """pinocchio's model of the URDF, reduced to its first ``n_joints`` joints (the Panda's
    fingers locked)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(path))
    if n_joints is not None and model.nq > n_joints:
        locked = list(range(n_joints + 1, model.njoints))
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    return model


def arm_from_model(model, name: str = "arm") -> SpatialArm:
    """The SpatialArm of a pinocchio model of revolute joints (R_i, p_i from the joint
    placements, the axes from the joint types, the inertias about the centres of mass)."""
    rotations, translations, axes, masses, coms, inertias = [], [], [], [], [], []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        kind = joint.shortname()
        if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            axis = np.eye(3)["XYZ".index(kind[-1])]
        elif kind == "JointModelRevoluteUnaligned":
            axis = np.asarray(joint.extract().axis)
        else:
            raise ValueError(f"joint {model.names[i]}: {kind} is not revolute")
        placement = model.jointPlacements[i]
        inertia = model.inertias[i]
        rotations.append(np.asarray(placement.rotation))
        translations.append(np.asarray(placement.translation))
        axes.append(axis)
        masses.append(inertia.mass)
        coms.append(np.asarray(inertia.lever))
        inertias.append(np.asarray(inertia.inertia))
    return SpatialArm(rotations=rotations, translations=translations, axes=axes, masses=masses,
                      coms=coms, inertias=inertias, gravity=tuple(model.gravity.linear),
                      name=name)


def ur5():
    """(pinocchio model, SpatialArm) of the UR5 (6 joints)."""
    model = pinocchio_model(UR5)
    return model, arm_from_model(model, "ur5")


def panda():
    """(pinocchio model, SpatialArm) of the Panda's arm (7 joints, the fingers locked)."""
    model = pinocchio_model(PANDA, 7)
    return model, arm_from_model(model, "panda")
