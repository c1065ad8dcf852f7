"""A spatial serial arm of revolute joints (what a URDF describes) and its dynamics, in numpy.

Frames: F_0 is the base (world). F_i is fixed to link i. At q_i = 0, F_i sits in F_{i-1} at
rotation R_i and translation p_i; link i turns about the unit axis a_i (given in F_i) by q_i, so
the transform F_i -> F_{i-1} is (R_i Rot(a_i, q_i), p_i): a point x_i of F_i is
R_i Rot(a_i, q_i) x_i + p_i in F_{i-1}. Link i has mass m_i, centre of mass c_i (in F_i) and
inertia I_i about c_i (axes of F_i). A tool frame sits in F_J at (tip_rotation, tip_translation);
an optional payload is a point mass m_p at the tool frame's origin with an isotropic inertia I_p
about it. Gravity is a vector in F_0 (e.g. (0, 0, -9.81)).

The dynamics (:func:`inverse_dynamics`, recursive Newton-Euler in link frames, Luh, Walker and
Paul's form) sees the payload merged into the last link (:meth:`SpatialArm.link_inertials`, the
parallel-axis theorem), so no kernel has a payload term. With E_i = (R_i Rot(a_i, q_i))^T, the
rotation of vectors from F_{i-1} into F_i:

* forward, base to tip: w_i = E_i w_{i-1} + a_i qd_i (rad/s),
  wd_i = E_i wd_{i-1} + a_i qdd_i + (E_i w_{i-1}) x (a_i qd_i) (rad/s^2),
  v_i = E_i (v_{i-1} + wd_{i-1} x p_i + w_{i-1} x (w_{i-1} x p_i)), the acceleration of F_i's
  origin (m/s^2), from v_0 = -g (gravity as an upward acceleration of the base);
* at each link: F_i = m_i (v_i + wd_i x c_i + w_i x (w_i x c_i)) (N),
  N_i = I_i wd_i + w_i x (I_i w_i) (Nm, about c_i);
* backward, tip to base: f_i = F_i + E_{i+1}^T f_{i+1},
  n_i = N_i + c_i x F_i + E_{i+1}^T n_{i+1} + p_{i+1} x (E_{i+1}^T f_{i+1}), the force and the
  moment about F_i's origin that link i - 1 exerts on link i; the torque is Gamma_i = a_i . n_i.

Shapes: any leading shape (..., J), batch first; SI units (rad, m, kg, s, N, Nm).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Largest number of joints a :class:`SpatialArm` may have (the Panda has 7).
MAX_SPATIAL_JOINTS = 7

_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
#: Tolerance of the checks of rotations (orthonormal), axes (unit) and inertias (symmetric,
#: positive semi-definite), relative to 1 or to the inertia's size: URDF files give 6-9 digits.
_TOLERANCE = 1e-6


def _array(name: str, values, shape: tuple[int, ...]) -> np.ndarray:
    """``values`` as a finite float64 array of ``shape``, or a ValueError naming the field."""
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers of shape {shape}, got {values!r}") from None
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def _tuples(array: np.ndarray):
    """A float array as nested tuples of Python floats (hashable, exact)."""
    if array.ndim == 0:
        return float(array)
    return tuple(_tuples(row) for row in array)


def _rotation(name: str, values) -> np.ndarray:
    """A proper rotation matrix (3, 3), or a ValueError naming the field."""
    rotation = _array(name, values, (3, 3))
    if (np.abs(rotation @ rotation.T - np.eye(3)).max() > _TOLERANCE
            or np.linalg.det(rotation) <= 0):
        raise ValueError(f"{name} must be a proper rotation (orthonormal, det +1), "
                         f"got {rotation.tolist()}")
    return rotation


def _scalar(name: str, value, minimum: float = 0.0) -> float:
    """A finite float >= minimum, or a ValueError naming the field."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(value) and value >= minimum):
        raise ValueError(f"{name} must be finite and >= {minimum}, got {value}")
    return value


def _positive_limits(name: str, values, n_joints: int) -> tuple[float, ...] | None:
    """J limits > 0 (inf allowed) as floats, None kept, or a ValueError naming the field."""
    if values is None:
        return None
    try:
        limits = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n_joints} numbers, got {values!r}") from None
    if limits.shape != (n_joints,):
        raise ValueError(f"{name} must have shape ({n_joints},), got {limits.shape}")
    if not np.all(limits > 0):  # also refuses NaN
        raise ValueError(f"{name} must be > 0 (inf allowed), got {limits.tolist()}")
    return _tuples(limits)


@dataclass(frozen=True)
class SpatialArm:
    """A serial chain of J >= 1 revolute joints in 3-D, J <= MAX_SPATIAL_JOINTS (= 7).

    See the module docstring for the frames. All fields are tuples of floats after construction
    (hashable, comparable), validated in __post_init__ with ValueErrors that name the field.

    Attributes:
        rotations: (J, 3, 3) R_i, proper rotations.
        translations: (J, 3) p_i in m.
        axes: (J, 3) a_i in F_i, unit vectors (normalised on construction).
        masses: (J,) m_i in kg, each >= 0 (a massless link is allowed), total > 0.
        coms: (J, 3) c_i, the centre of mass of link i in F_i, m.
        inertias: (J, 3, 3) I_i about the centre of mass, axes of F_i, kg m^2, symmetric
            positive semi-definite (symmetrised on construction).
        tip_rotation: (3, 3) the tip (tool) frame's rotation in F_J.
        tip_translation: (3,) the tip frame's origin in F_J, m.
        payload_mass: kg, a point mass at the tip frame's origin, >= 0.
        payload_inertia: kg m^2, isotropic about the tip frame's origin, >= 0.
        gravity: (3,) the gravitational acceleration in F_0, m/s^2, e.g. (0, 0, -9.81).
        joint_limits: None, or (J, 2) (low, high) in rad with low < high (+-inf allowed).
        velocity_limits: None, or (J,) rad/s, > 0 (inf allowed).
        torque_limits: None, or (J,) Nm, > 0 (inf allowed).
        joint_names: None, or (J,) str, for reports.
        name: a label for reports.
    """

    rotations: tuple
    translations: tuple
    axes: tuple
    masses: tuple
    coms: tuple
    inertias: tuple
    tip_rotation: tuple = _IDENTITY
    tip_translation: tuple = (0.0, 0.0, 0.0)
    payload_mass: float = 0.0
    payload_inertia: float = 0.0
    gravity: tuple = (0.0, 0.0, 0.0)
    joint_limits: tuple | None = None
    velocity_limits: tuple | None = None
    torque_limits: tuple | None = None
    joint_names: tuple | None = None
    name: str = "arm"

    def __post_init__(self) -> None:
        try:
            n_joints = len(self.masses)
        except TypeError:
            raise ValueError(f"masses must be a sequence of numbers, "
                             f"got {self.masses!r}") from None
        if not 1 <= n_joints <= MAX_SPATIAL_JOINTS:
            raise ValueError(f"masses has {n_joints} values: a spatial arm has 1 to "
                             f"{MAX_SPATIAL_JOINTS} joints")
        masses = _array("masses", self.masses, (n_joints,))
        if masses.min() < 0:
            raise ValueError(f"masses must be >= 0 (kg), got {masses.tolist()}")
        if not masses.sum() > 0:
            raise ValueError(f"masses must have a positive total (kg), got {masses.tolist()}")
        rotations = np.array([_rotation(f"rotations[{i}]", r) for i, r in
                              enumerate(_array_rows("rotations", self.rotations, n_joints))])
        translations = _array("translations", self.translations, (n_joints, 3))
        axes = _array("axes", self.axes, (n_joints, 3))
        norms = np.linalg.norm(axes, axis=1)
        if np.abs(norms - 1).max() > _TOLERANCE:
            raise ValueError(f"axes must be unit vectors, got {axes.tolist()}")
        axes = axes / norms[:, None]
        coms = _array("coms", self.coms, (n_joints, 3))
        inertias = _array("inertias", self.inertias, (n_joints, 3, 3))
        for i, inertia in enumerate(inertias):
            size = max(np.abs(inertia).max(), 1e-300)
            if np.abs(inertia - inertia.T).max() > _TOLERANCE * size:
                raise ValueError(f"inertias[{i}] must be symmetric, got {inertia.tolist()}")
            if np.linalg.eigvalsh(0.5 * (inertia + inertia.T)).min() < -_TOLERANCE * size:
                raise ValueError(f"inertias[{i}] must be positive semi-definite (kg m^2), "
                                 f"got {inertia.tolist()}")
        inertias = 0.5 * (inertias + inertias.transpose(0, 2, 1))
        tip_rotation = _rotation("tip_rotation", self.tip_rotation)
        tip_translation = _array("tip_translation", self.tip_translation, (3,))
        gravity = _array("gravity", self.gravity, (3,))
        joint_limits = None
        if self.joint_limits is not None:
            try:
                limits = np.array(self.joint_limits, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"joint_limits must be {n_joints} pairs (low, high) in rad, "
                                 f"got {self.joint_limits!r}") from None
            if limits.shape != (n_joints, 2):
                raise ValueError(f"joint_limits must have shape ({n_joints}, 2), "
                                 f"got {limits.shape}")
            for i, (low, high) in enumerate(limits):
                if not low < high:  # also refuses NaN
                    raise ValueError(f"joint_limits of joint {i + 1} must have low < high, "
                                     f"got ({low}, {high})")
            joint_limits = _tuples(limits)
        joint_names = None
        if self.joint_names is not None:
            joint_names = tuple(str(name) for name in self.joint_names)
            if len(joint_names) != n_joints:
                raise ValueError(f"joint_names has {len(joint_names)} names for "
                                 f"{n_joints} joints")
        values = {
            "rotations": _tuples(rotations), "translations": _tuples(translations),
            "axes": _tuples(axes), "masses": _tuples(masses), "coms": _tuples(coms),
            "inertias": _tuples(inertias), "tip_rotation": _tuples(tip_rotation),
            "tip_translation": _tuples(tip_translation),
            "payload_mass": _scalar("payload_mass", self.payload_mass),
            "payload_inertia": _scalar("payload_inertia", self.payload_inertia),
            "gravity": _tuples(gravity), "joint_limits": joint_limits,
            "velocity_limits": _positive_limits("velocity_limits", self.velocity_limits,
                                                n_joints),
            "torque_limits": _positive_limits("torque_limits", self.torque_limits, n_joints),
            "joint_names": joint_names, "name": str(self.name)}
        for field, value in values.items():
            object.__setattr__(self, field, value)

    @property
    def n_joints(self) -> int:
        """Number of joints (and moving links), J."""
        return len(self.masses)

    @property
    def is_paper_model(self) -> bool:
        """False: the paper's closed form (a planar 3-bar arm) never applies to a spatial arm."""
        return False

    @property
    def has_gravity(self) -> bool:
        """Whether any component of gravity is non-zero."""
        return any(g != 0 for g in self.gravity)

    @property
    def gravity_magnitude(self) -> float:
        """|gravity| in m/s^2."""
        return math.sqrt(sum(g * g for g in self.gravity))

    def frame_origins(self, q: np.ndarray) -> np.ndarray:
        """The base's, every joint's and the tip's origin in F_0.

        Args:
            q: joint angles in rad, shape (..., J).

        Returns:
            Points in m, shape (..., J + 2, 3): the base origin, the origins of F_1..F_J (on
            the joint axes), the tip frame's origin.
        """
        frames, origins = link_poses(q, self)
        tip = origins[..., -1, :] + _out_of(frames[..., -1, :, :], np.asarray(self.tip_translation))
        base = np.zeros(origins.shape[:-2] + (1, 3))
        return np.concatenate([base, origins, tip[..., None, :]], axis=-2)

    def _per_joint(self, values: np.ndarray) -> np.ndarray:
        """``values`` as floats whose last axis has J entries, or a ValueError."""
        values = np.asarray(values, dtype=float)
        if values.ndim < 1 or values.shape[-1] != self.n_joints:
            raise ValueError(f"expected a last axis of {self.n_joints} joints, got shape "
                             f"{values.shape}")
        return values

    @classmethod
    def from_planar(cls, arm) -> "SpatialArm":
        """The planar :class:`search.dynamics.arm.Arm` as a chain of parallel z axes.

        Link i's frame has x along the link (joint i to joint i + 1), z normal to the plane: the
        rotations are the identity, p_1 = 0 and p_i = (l_{i-1}, 0, 0), the centre of mass at
        (c_i, 0, 0), the inertia diag(0, I_i, I_i) (a thin bar's: only I_zz acts in the plane),
        the tip at (l_J, 0, 0), gravity (0, -g, 0), the payload and the limits as given.
        """
        lengths, masses, coms, inertias = arm.link_parameters()
        n_joints = arm.n_joints
        return cls(
            rotations=(_IDENTITY,) * n_joints,
            translations=[(0.0, 0.0, 0.0)] + [(float(length), 0.0, 0.0)
                                              for length in lengths[:-1]],
            axes=((0.0, 0.0, 1.0),) * n_joints,
            masses=masses,
            coms=[(float(c), 0.0, 0.0) for c in coms],
            inertias=[np.diag([0.0, inertia, inertia]) for inertia in inertias],
            tip_translation=(float(lengths[-1]), 0.0, 0.0),
            payload_mass=arm.payload_mass,
            payload_inertia=arm.payload_inertia,
            gravity=(0.0, -float(arm.gravity), 0.0),
            joint_limits=arm.joint_limits,
            torque_limits=arm.torque_limits,
            name=arm.name)


def _array_rows(name: str, values, n_joints: int) -> np.ndarray:
    """``values`` as a finite (J, 3, 3) array, or a ValueError naming the field."""
    return _array(name, values, (n_joints, 3, 3))


def axis_rotations(axes: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rot(a_i, q_i) by Rodrigues' formula, shape (..., J, 3, 3), for unit axes (J, 3) and
    angles q (..., J) in rad."""
    axes = np.asarray(axes, dtype=float)
    cross = np.zeros(axes.shape + (3,))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    cross = cross - cross.transpose(0, 2, 1)
    outer = axes[:, :, None] * axes[:, None, :]
    s, c = np.sin(q)[..., None, None], np.cos(q)[..., None, None]
    return c * np.eye(3) + s * cross + (1 - c) * outer


def joint_rotations(q: np.ndarray, arm: SpatialArm) -> np.ndarray:
    """R_i Rot(a_i, q_i), the rotation of F_i in F_{i-1}, shape (..., J, 3, 3)."""
    return np.asarray(arm.rotations) @ axis_rotations(arm.axes, q)


def link_inertials(arm: SpatialArm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The links' masses (J,) kg, centres of mass (J, 3) m in F_i and inertias about them
    (J, 3, 3) kg m^2, with the payload merged into the last link (parallel-axis theorem).

    The payload is a point mass m_p at the tip's origin t with the isotropic inertia I_p about
    t; the merged link has mass m_J + m_p, centre c = (m_J c_J + m_p t) / (m_J + m_p) and inertia
    I_J + m_J S(c_J - c) + I_p 1 + m_p S(t - c) about c, S(d) = |d|^2 1 - d d^T.
    """
    masses = np.array(arm.masses)
    coms = np.array(arm.coms)
    inertias = np.array(arm.inertias)
    if arm.payload_mass == 0 and arm.payload_inertia == 0:
        return masses, coms, inertias
    tip = np.array(arm.tip_translation)
    link_mass, payload_mass = masses[-1], arm.payload_mass
    total = link_mass + payload_mass
    centre = coms[-1] if total == 0 else (link_mass * coms[-1] + payload_mass * tip) / total

    def shift(d: np.ndarray) -> np.ndarray:
        return d @ d * np.eye(3) - np.outer(d, d)

    inertias[-1] = (inertias[-1] + link_mass * shift(coms[-1] - centre)
                    + arm.payload_inertia * np.eye(3) + payload_mass * shift(tip - centre))
    masses[-1] = total
    coms[-1] = centre
    return masses, coms, inertias


def _states(arm: SpatialArm, *arrays: np.ndarray) -> list[np.ndarray]:
    """The arrays as floats broadcast to one shape whose last axis has J entries."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in arrays))
    if arrays[0].ndim < 1 or arrays[0].shape[-1] != arm.n_joints:
        raise ValueError(f"joint arrays need a last axis of {arm.n_joints} joints (the arm's), "
                         f"got shape {arrays[0].shape}")
    return arrays


def _into(rotation: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """rotation^T vector for stacks (..., 3, 3) and (..., 3): a vector of F_{i-1} in F_i."""
    return np.einsum("...ji,...j->...i", rotation, vector)


def _out_of(rotation: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """rotation vector: a vector of F_i in F_{i-1}."""
    return np.einsum("...ij,...j->...i", rotation, vector)


def inverse_dynamics(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, arm: SpatialArm,
                     gravity: bool = True) -> np.ndarray:
    """Joint torques by recursive Newton-Euler (see the module docstring), any leading shape.

    Args:
        q: joint angles in rad, shape (..., J).
        qd: joint speeds in rad/s, shape (..., J) (broadcast with q).
        qdd: joint accelerations in rad/s^2, shape (..., J).
        arm: the arm.
        gravity: False leaves the arm's gravity out (the mass matrix's columns).

    Returns:
        Gamma in Nm, shape (..., J): the torque each joint's drive applies to its link, about
        the joint's axis.
    """
    q, qd, qdd = _states(arm, q, qd, qdd)
    n_joints = arm.n_joints
    masses, coms, inertias = link_inertials(arm)
    axes = np.array(arm.axes)
    translations = np.array(arm.translations)
    rotations = joint_rotations(q, arm)                 # (..., J, 3, 3), F_i in F_{i-1}
    batch = q.shape[:-1]
    w = np.zeros(batch + (3,))
    wd = np.zeros(batch + (3,))
    v = np.broadcast_to(-np.array(arm.gravity) if gravity else np.zeros(3), batch + (3,))
    forces, moments = [], []
    for i in range(n_joints):
        rotation = rotations[..., i, :, :]
        p = translations[i]
        v = _into(rotation, v + np.cross(wd, p) + np.cross(w, np.cross(w, p)))
        w_in = _into(rotation, w)
        spin = axes[i] * qd[..., i, None]
        w = w_in + spin
        wd = _into(rotation, wd) + axes[i] * qdd[..., i, None] + np.cross(w_in, spin)
        com_acceleration = v + np.cross(wd, coms[i]) + np.cross(w, np.cross(w, coms[i]))
        forces.append(masses[i] * com_acceleration)
        moments.append(np.einsum("ij,...j->...i", inertias[i], wd)
                       + np.cross(w, np.einsum("ij,...j->...i", inertias[i], w)))
    torque = np.empty(q.shape)
    f = np.zeros(batch + (3,))
    n = np.zeros(batch + (3,))
    for i in range(n_joints - 1, -1, -1):
        if i < n_joints - 1:
            rotation = rotations[..., i + 1, :, :]
            f = _out_of(rotation, f)
            n = _out_of(rotation, n) + np.cross(translations[i + 1], f)
        n = n + moments[i] + np.cross(coms[i], forces[i])
        f = f + forces[i]
        torque[..., i] = n @ axes[i]
    return torque


def mass_matrix(q: np.ndarray, arm: SpatialArm) -> np.ndarray:
    """The joint-space inertia matrix A(q) (Gamma = A(q) qdd + velocity and gravity terms).

    Column j is the RNE torque of a unit acceleration of joint j at rest without gravity.

    Args:
        q: joint angles in rad, shape (..., J).
        arm: the arm.

    Returns:
        A in kg m^2, shape (..., J, J), symmetric (to rounding).
    """
    (q,) = _states(arm, q)
    unit = np.eye(arm.n_joints)
    zero = np.zeros(arm.n_joints)
    columns = [inverse_dynamics(q, zero, unit[j], arm, gravity=False)
               for j in range(arm.n_joints)]
    return np.stack(columns, axis=-1)


def link_poses(q: np.ndarray, arm: SpatialArm) -> tuple[np.ndarray, np.ndarray]:
    """The rotations (..., J, 3, 3) and origins (..., J, 3) (m) of F_1..F_J in F_0."""
    q = arm._per_joint(q)
    rotations = joint_rotations(q, arm)
    rotation = np.broadcast_to(np.eye(3), q.shape[:-1] + (3, 3))
    origin = np.zeros(q.shape[:-1] + (3,))
    frames, origins = [], []
    for i in range(arm.n_joints):
        origin = origin + _out_of(rotation, np.asarray(arm.translations[i]))
        rotation = rotation @ rotations[..., i, :, :]
        frames.append(rotation)
        origins.append(origin)
    return np.stack(frames, axis=-3), np.stack(origins, axis=-2)


def potential_energy(q: np.ndarray, arm: SpatialArm) -> np.ndarray:
    """V = -sum_i m_i g . x_ci in J (x_ci the centre of mass of link i in F_0, m; the payload
    at the tip included); 0 without gravity. From the link poses, not from RNE.

    Args:
        q: joint angles in rad, shape (..., J).
        arm: the arm.

    Returns:
        V in J, shape (...).
    """
    masses, coms, _ = link_inertials(arm)
    frames, origins = link_poses(q, arm)
    centres = origins + np.einsum("...ij,...j->...i", frames, coms)
    return -(centres @ np.array(arm.gravity)) @ masses


def kinetic_energy(q: np.ndarray, qd: np.ndarray, arm: SpatialArm) -> np.ndarray:
    """K = qd^T A(q) qd / 2 in J, shape (...), for q, qd (..., J)."""
    q, qd = _states(arm, q, qd)
    return 0.5 * np.einsum("...i,...ij,...j->...", qd, mass_matrix(q, arm), qd)
