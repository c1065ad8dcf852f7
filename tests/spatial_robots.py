"""Real arms for the spatial tests: the UR5 and the Panda of configs/robots/ (example-robot-data's
URDF files), as SpatialArms by search.dynamics.urdf.load_urdf and as pinocchio models (the
oracle) read from the same files."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from search.dynamics.spatial import SpatialArm
from search.dynamics.urdf import load_urdf

ROBOTS = Path(__file__).resolve().parents[1] / "configs" / "robots"
UR5 = ROBOTS / "ur5.urdf"
PANDA = ROBOTS / "panda.urdf"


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
    """The SpatialArm of a pinocchio model of revolute joints built in a test (R_i, p_i from
    the joint placements, the axes from the joint types, the inertias about the centres of
    mass, pinocchio's gravity)."""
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
    """(pinocchio model, SpatialArm) of the UR5 (6 joints, to tool0)."""
    return pinocchio_model(UR5), load_urdf(UR5, tip_link="tool0")


def panda():
    """(pinocchio model, SpatialArm) of the Panda's arm (7 joints, to panda_hand_tcp; the
    fingers locked in pinocchio's model)."""
    return pinocchio_model(PANDA, 7), load_urdf(PANDA, tip_link="panda_hand_tcp")
