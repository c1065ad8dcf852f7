"""Recursive Newton-Euler of a spatial arm, fused with the energy measures, compiled per arm (numba).

The same contracts as :mod:`search.dynamics.rne_kernels` (:func:`measures_fused`,
:func:`evaluate_rne_fused` on sampled angles with the paper's forward differences,
:func:`evaluate_states_rne_fused` on exact states at quadrature nodes) for a
:class:`search.dynamics.spatial.SpatialArm`, plus :func:`torques_fused`, the torques alone. The
recursion is :mod:`search.dynamics.spatial`'s, which is the reference (agreement ~1e-15 relative).

How it is made fast (measured against pinocchio's ``rneaInParallel`` in ``search bench``):

* **One kernel per arm, generated.** :func:`kernel_source` writes the recursion for the arm at
  hand as straight-line Python, the arm's constants as float literals (``repr`` is exact), every
  product with an exact 0 or +-1 dropped or reduced to a sign, and the result is compiled by
  numba (:func:`compiled`, cached per arm: a SpatialArm is hashable). Real arms' placements are
  mostly signed permutations and their inertia tensors often diagonal, so most of a general 3-D
  recursion vanishes.
* **Every joint turns about z.** Each link frame is turned by a constant rotation A_i with
  A_i z = a_i (a signed permutation when a_i is a coordinate axis); then Rot(a_i, q_i) is a plain
  (cos, sin) rotation about z and the torque is the moment's z component. The frame change is
  folded into the constants: R'_i = A_{i-1}^T R_i A_i, p'_i = A_{i-1}^T p_i, and the link's
  centre of mass and inertia turned by A_i^T. Entries of R'_i within 1e-14 of 0 or +-1 are
  taken as exact (rotations from a URDF's rpy carry cos(pi / 2) = 6e-17).
* **Moments about the joint.** Each link's force is m v + wd x h + w x (w x h) and its moment
  about the frame origin I_o wd + w x (I_o w) + h x v, with h = m c and I_o the inertia about
  the origin (constants): no centre-of-mass acceleration is formed.
* **Blocks of samples, vectorised.** Samples go through in blocks of ``BLOCK`` (64): their
  angles, speeds and accelerations are laid out joint by joint (structure of arrays) in one
  scratch array, a branch-free sin/cos (:func:`sincos_source`: a Cody-Waite reduction by
  pi / 2 and fdlibm's kernel polynomials, within about 1 ulp of libm; libm itself for
  |x| >= 4e5 and non-finite x) and the recursion then run as loops over the block's samples
  whose bodies LLVM vectorises (AVX2: 4 samples per instruction). The body is compiled with
  floating-point contraction (fused multiply-adds) allowed, nothing else.
* **Measures lane by lane.** The running sums (absolute work, positive work, squared torque)
  and maxima (peak torque) are kept per lane of the block, in vectorised loops: lane b sums
  the samples b, b + BLOCK, b + 2 BLOCK, ... in order; at the end of a trajectory the lanes'
  sums are added in lane order and their maxima taken (NaN as soon as one torque is NaN). A
  fixed order, so the same bits on every run and thread count; it differs from numpy's
  (pairwise) sums by rounding only, ~1e-16 relative. Lanes past a trajectory's end are fed
  zeros and masked out. The block's angles, speeds and accelerations are copied in sample by
  sample, the J joints of a sample unrolled. No (P, N, J) temporary: the scratch is a few
  tens of kB per trajectory.

Trajectories are spread over threads in contiguous chunks (Python threads: the compiled walker
releases the GIL; one compiled driver per arm, and nothing to break on fork), each trajectory
computed alone in a fixed order, so the results do not depend on the thread count (bit for
bit); ``threads`` is read as by :func:`search.dynamics.closed_form_kernels.run_kernel` (None:
numba's current setting; 1: the calling thread).

Compilation: the generated source is written to a module file named by its hash (in numba's
cache directory if set, else ``~/.cache/search/spatial_kernels``, else the temporary directory)
and imported, so numba's on-disk cache, keyed by that file, serves every later process and
worker: the first process on a machine compiles an arm's kernel (on this 2-core machine 5.6 s
for the UR5 and 6.8 s for the Panda at a load average of 2.9, 8 to 11 s at 4.5 to 5.5), every
later one loads it (0.04 s; ``search bench`` prints the first call's time).

Every other constant is kept as it is: a URDF's pi / 2 written as 1.570796325 costs the few
terms of its cos, 5e-12.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

import numpy as np

from search.dynamics import closed_form_kernels
from search.dynamics.evaluation import Evaluation, trajectory_batch
from search.dynamics.measures import Measures
from search.dynamics.spatial import SpatialArm, link_inertials

#: Samples per block: the length of the vectorised loops. The scratch is about 11 J x BLOCK
#: doubles.
BLOCK = 64

#: Entries of the folded rotations this close to 0 or +-1 are taken as exact.
SNAP = 1e-14


# -- the arm in z-axis frames ------------------------------------------------------------------

def _axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation A with A e_z = axis: a signed permutation for a coordinate axis, else any."""
    axis = np.asarray(axis, dtype=float)
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[k]) - 1.0) <= SNAP:
        u = np.eye(3)[(k + 1) % 3]
        v = np.eye(3)[(k + 2) % 3]
        if axis[k] < 0:
            u = -u
        return np.column_stack([u, v, np.sign(axis[k]) * np.eye(3)[k]])
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = np.cross(helper, axis)
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(axis, u), axis])


def _snap(matrix: np.ndarray) -> np.ndarray:
    """Entries within SNAP of 0, 1 or -1 set to exactly that."""
    matrix = np.array(matrix, dtype=float)
    for target in (0.0, 1.0, -1.0):
        matrix[np.abs(matrix - target) <= SNAP] = target
    return matrix


def z_axis_arm(arm: SpatialArm) -> dict:
    """The arm in frames whose joint axes are z (see the module docstring), payload merged.

    Returns a dict of arrays: ``rotations`` (J, 3, 3) R'_i, ``translations`` (J, 3) p'_i,
    ``moments`` (J, 3) h_i = m_i c'_i (kg m), ``masses`` (J,), ``inertias`` (J, 3, 3) I_o about
    the frame origin (kg m^2), ``gravity`` (3,) in F_0.
    """
    masses, coms, inertias = link_inertials(arm)
    frames = [_axis_frame(axis) for axis in arm.axes]
    rotations, translations, moments, origin_inertias = [], [], [], []
    previous = np.eye(3)
    for i in range(arm.n_joints):
        a = frames[i]
        rotations.append(_snap(previous.T @ np.asarray(arm.rotations[i]) @ a))
        translations.append(previous.T @ np.asarray(arm.translations[i]))
        com = a.T @ coms[i]
        inertia = a.T @ inertias[i] @ a
        inertia = inertia + masses[i] * (com @ com * np.eye(3) - np.outer(com, com))
        moments.append(masses[i] * com)
        origin_inertias.append(0.5 * (inertia + inertia.T))
        previous = a
    return {"rotations": np.array(rotations), "translations": np.array(translations),
            "moments": np.array(moments), "masses": masses,
            "inertias": np.array(origin_inertias), "gravity": np.array(arm.gravity)}


# -- straight-line code with constants folded ----------------------------------------------------

class _Code:
    """Emits assignments of scalar expressions; a value is a float constant or a variable name,
    and products or sums with exact zeros and ones are folded away."""

    def __init__(self, prefix: str = "t"):
        self.lines: list[str] = []
        self.prefix = prefix
        self.count = 0

    def emit(self, expression: str) -> str:
        name = f"{self.prefix}{self.count}"
        self.count += 1
        self.lines.append(f"{name} = {expression}")
        return name

    @staticmethod
    def text(value) -> str:
        if isinstance(value, str):
            return value
        value = float(value)
        return repr(value) if value >= 0 else f"({value!r})"

    def neg(self, a):
        if not isinstance(a, str):
            return -a
        return self.emit(f"-{a}")

    def mul(self, a, b):
        if not isinstance(a, str) and not isinstance(b, str):
            return float(a) * float(b)
        if not isinstance(a, str):
            a, b = b, a
        if not isinstance(b, str):  # a variable times a constant
            if b == 0.0:
                return 0.0
            if b == 1.0:
                return a
            if b == -1.0:
                return self.neg(a)
        return self.emit(f"{self.text(a)} * {self.text(b)}")

    def add(self, a, b):
        if not isinstance(a, str) and not isinstance(b, str):
            return float(a) + float(b)
        if not isinstance(a, str) and a == 0.0:
            return b
        if not isinstance(b, str) and b == 0.0:
            return a
        return self.emit(f"{self.text(a)} + {self.text(b)}")

    def sub(self, a, b):
        if not isinstance(a, str) and not isinstance(b, str):
            return float(a) - float(b)
        if not isinstance(b, str) and b == 0.0:
            return a
        if not isinstance(a, str) and a == 0.0:
            return self.neg(b)
        return self.emit(f"{self.text(a)} - {self.text(b)}")

    def dot(self, coefficients, values):
        """sum_k coefficients[k] values[k], zero terms dropped, in order."""
        total = 0.0
        for c, v in zip(coefficients, values):
            total = self.add(total, self.mul(c, v))
        return total

    # vectors: lists of three values
    def vadd(self, a, b):
        return [self.add(x, y) for x, y in zip(a, b)]

    def cross(self, a, b):
        return [self.sub(self.mul(a[1], b[2]), self.mul(a[2], b[1])),
                self.sub(self.mul(a[2], b[0]), self.mul(a[0], b[2])),
                self.sub(self.mul(a[0], b[1]), self.mul(a[1], b[0]))]

    def matvec(self, matrix, v):
        return [self.dot(matrix[i], v) for i in range(3)]

    def matTvec(self, matrix, v):
        return [self.dot([matrix[j][i] for j in range(3)], v) for i in range(3)]

    def rz_into(self, s, c, v):
        """Rz(q)^T v: a vector of the joint's parent-side frame into the turned frame."""
        return [self.add(self.mul(c, v[0]), self.mul(s, v[1])),
                self.sub(self.mul(c, v[1]), self.mul(s, v[0])), v[2]]

    def rz_out(self, s, c, v):
        """Rz(q) v."""
        return [self.sub(self.mul(c, v[0]), self.mul(s, v[1])),
                self.add(self.mul(s, v[0]), self.mul(c, v[1])), v[2]]


def _layout(n_joints: int) -> dict:
    """Offsets (in doubles) of the scratch rows: angles, sines, cosines, speeds, accelerations,
    torques and the lanes' running absolute work, positive work, squared torque and peak, each
    J rows of BLOCK; the lanes' weights and mask (1 for a sample of the block, 0 past its end),
    one row each; then J rows of BLOCK + 1 velocities (sampled paths)."""
    rows = {}
    names = ("q", "s", "c", "d", "a", "g", "wa", "wp", "sq", "pk")
    for k, name in enumerate(names):
        rows[name] = k * n_joints * BLOCK
    rows["w"] = len(names) * n_joints * BLOCK
    rows["m"] = rows["w"] + BLOCK
    rows["v"] = rows["m"] + BLOCK
    rows["size"] = rows["v"] + n_joints * (BLOCK + 1)
    return rows


def body_source(arm: SpatialArm) -> str:
    """The recursion of one sample as statements: reads s{i}, c{i}, d{i}, a{i} (sin, cos of
    q_i, qd_i, qdd_i), assigns g{i} (Gamma_i, Nm); see the module docstring."""
    model = z_axis_arm(arm)
    code = _Code()
    n = arm.n_joints
    s = [f"s{i}" for i in range(n)]
    c = [f"c{i}" for i in range(n)]
    d = [f"d{i}" for i in range(n)]
    a = [f"a{i}" for i in range(n)]
    w = [0.0, 0.0, 0.0]
    wd = [0.0, 0.0, 0.0]
    v = [-float(x) for x in model["gravity"]]  # gravity as an upward acceleration of the base
    forces, moments = [], []
    for i in range(n):
        rotation = model["rotations"][i].tolist()
        p = model["translations"][i].tolist()
        # forward: the origin's acceleration, then the angular speed and acceleration
        u = code.vadd(v, code.vadd(code.cross(wd, p), code.cross(w, code.cross(w, p))))
        v = code.rz_into(s[i], c[i], code.matTvec(rotation, u))
        w_in = code.rz_into(s[i], c[i], code.matTvec(rotation, w))
        wd_in = code.rz_into(s[i], c[i], code.matTvec(rotation, wd))
        w = [w_in[0], w_in[1], code.add(w_in[2], d[i])]
        wd = [code.add(wd_in[0], code.mul(w_in[1], d[i])),
              code.sub(wd_in[1], code.mul(w_in[0], d[i])), code.add(wd_in[2], a[i])]
        # the link's force and its moment about the frame origin
        h = model["moments"][i].tolist()
        inertia = model["inertias"][i].tolist()
        mass = float(model["masses"][i])
        force = code.vadd([code.mul(mass, x) for x in v],
                          code.vadd(code.cross(wd, h), code.cross(w, code.cross(w, h))))
        moment = code.vadd(code.vadd(code.matvec(inertia, wd),
                                     code.cross(w, code.matvec(inertia, w))),
                           code.cross(h, v))
        forces.append(force)
        moments.append(moment)
    torques = [None] * n
    f = [0.0, 0.0, 0.0]
    m = [0.0, 0.0, 0.0]
    for i in range(n - 1, -1, -1):
        if i < n - 1:  # the outer link's force and moment into this link's frame
            rotation = model["rotations"][i + 1].tolist()
            p = model["translations"][i + 1].tolist()
            f = code.matvec(rotation, code.rz_out(s[i + 1], c[i + 1], f))
            m = code.vadd(code.matvec(rotation, code.rz_out(s[i + 1], c[i + 1], m)),
                          code.cross(p, f))
        m = code.vadd(m, moments[i])
        f = code.vadd(f, forces[i])
        torques[i] = m[2]
    lines = list(code.lines)
    for i, torque in enumerate(torques):
        lines.append(f"g{i} = {code.text(torque)}")
    return "\n".join(lines)


def sincos_source(x: str, s: str, c: str, indent: str) -> str:
    """Branch-free statements setting s, c = sin x, cos x (vectorisable): x = n pi / 2 + y0 + y1
    by Cody-Waite (33 + 53 bits of pi / 2, exact for |x| < 4e5), fdlibm's kernel polynomials on
    [-pi/4, pi/4], the quadrant by selects. Wrong for |x| >= 4e5 and non-finite x: the caller
    replaces those by libm's."""
    lines = f"""\
fn = ({x} * {closed_form_kernels._INVPIO2!r} + {closed_form_kernels._TO_INT!r}) - {closed_form_kernels._TO_INT!r}
rr = {x} - fn * {closed_form_kernels._PIO2_1!r}
ww = fn * {closed_form_kernels._PIO2_1T!r}
y0 = rr - ww
y1 = (rr - y0) - ww
zz = y0 * y0
z2 = zz * zz
vv = zz * y0
rs = {closed_form_kernels._S2!r} + zz * ({closed_form_kernels._S3!r} + zz * {closed_form_kernels._S4!r}) + zz * z2 * ({closed_form_kernels._S5!r} + zz * {closed_form_kernels._S6!r})
ss = y0 - ((zz * (0.5 * y1 - vv * rs) - y1) - vv * ({closed_form_kernels._S1!r}))
rc = zz * ({closed_form_kernels._C1!r} + zz * ({closed_form_kernels._C2!r} + zz * {closed_form_kernels._C3!r})) + z2 * z2 * ({closed_form_kernels._C4!r} + zz * ({closed_form_kernels._C5!r} + zz * ({closed_form_kernels._C6!r})))
hz = 0.5 * zz
w1 = 1.0 - hz
cc = w1 + (((1.0 - w1) - hz) + (zz * rc - y0 * y1))
half = fn * 0.5
odd = half - np.floor(half)
quarter = fn * 0.25
quadrant = 4.0 * (quarter - np.floor(quarter))
sa = cc if odd != 0.0 else ss
ca = ss if odd != 0.0 else cc
{s} = -sa if quadrant >= 2.0 else sa
{c} = -ca if (quadrant == 1.0 or quadrant == 2.0) else ca
"""
    return "\n".join(indent + line for line in lines.splitlines())


def _indent(text: str, indent: str) -> str:
    return "\n".join(indent + line for line in text.splitlines())


def kernel_source(arm: SpatialArm) -> str:
    """The Python source of ``arm``'s kernels (see the module docstring): a module that needs
    only numpy and numba, with the walker of one trajectory and its driver (``walk``; see
    :class:`Kernels`)."""
    n = arm.n_joints
    rows = _layout(n)
    block = BLOCK
    joints = range(n)
    limit = closed_form_kernels._REDUCE_LIMIT

    def row(name: str, j: int, lane: str = "b") -> str:
        return f"buf[{rows[name] + j * block} + {lane}]"

    reads = "\n".join(f"s{j} = {row('s', j)}\nc{j} = {row('c', j)}\nd{j} = {row('d', j)}\n"
                      f"a{j} = {row('a', j)}" for j in joints)
    writes = "\n".join(f"{row('g', j)} = g{j}" for j in joints)
    wa, wp, sq, pk, g, d = (rows[k] for k in ("wa", "wp", "sq", "pk", "g", "d"))
    def vrow(j: int, lane: str = "b") -> str:
        return f"buf[{rows['v'] + j * (block + 1)} + {lane}]"

    fill_speeds = "\n".join(f"                {vrow(j)} = (x[k + 1, {j}] - x[k, {j}]) / dt"
                             for j in joints)
    fill_sampled = "\n".join(
        f"                {row('q', j)} = x[k, {j}]\n"
        f"                {row('d', j)} = {vrow(j)}\n"
        f"                {row('a', j)} = ({vrow(j, 'b + 1')} - {vrow(j)}) / dt" for j in joints)
    fill_states = "\n".join(
        f"                {row(name, j)} = {source}[k, {j}]"
        for j in joints for name, source in (("q", "x"), ("d", "v"), ("a", "u")))
    walk = f"""\
    x, v, u = q[p], qd[p], qdd[p]
    w = weights[0] if weights.shape[0] == 1 else weights[p]
    buf = np.zeros({rows["size"]})
    n_samples = x.shape[0] - 2 if sampled else x.shape[0]
    for k0 in range(0, n_samples, {block}):
        nb = min({block}, n_samples - k0)
        # the block's angles, speeds and accelerations, joint by joint
        if sampled:  # the paper's forward differences, numpy's operations, unrolled
            for b in range(nb + 1):
                k = k0 + b
{fill_speeds}
            for b in range(nb):
                k = k0 + b
{fill_sampled}
        else:  # sample by sample: each reads its row of J joints, unrolled
            for b in range(nb):
                k = k0 + b
{fill_states}
        if nb < {block}:  # past the end: zeros, whose finite torques the mask then drops
            for j in range({n}):
                for b in range(nb, {block}):
                    buf[{rows["q"]} + j * {block} + b] = 0.0
                    buf[{rows["d"]} + j * {block} + b] = 0.0
                    buf[{rows["a"]} + j * {block} + b] = 0.0
        _sincos_block(buf)  # sin and cos of every angle of the block (vectorised)
        _body(buf)  # the recursion, sample by sample (vectorised)
        if keep:
            for j in range({n}):
                for b in range(nb):
                    out[p, k0 + b, j] = buf[{rows["g"]} + j * {block} + b]
        # the lanes' weights, and the mask that keeps the lanes past the block's end out
        for b in range({block}):
            if b < nb:
                buf[{rows["w"]} + b] = 1.0 if sampled else w[k0 + b]
                buf[{rows["m"]} + b] = 1.0
            else:
                buf[{rows["w"]} + b] = 0.0
                buf[{rows["m"]} + b] = 0.0
        # the measures, lane by lane (vectorised): each lane sums its samples in order
        for j in range({n}):
            for b in range({block}):
                i = j * {block} + b
                gi = buf[{g} + i]
                weight = buf[{rows["w"]} + b]
                power = gi * buf[{d} + i]
                buf[{wa} + i] += abs(power) * weight
                magnitude = abs(gi) * buf[{rows["m"]} + b]
                current = buf[{pk} + i]
                buf[{pk} + i] = magnitude if (magnitude > current or magnitude != magnitude) else current
        if full:
            for j in range({n}):
                for b in range({block}):
                    i = j * {block} + b
                    gi = buf[{g} + i]
                    weight = buf[{rows["w"]} + b]
                    power = gi * buf[{d} + i]
                    buf[{wp} + i] += (0.0 if power <= 0.0 else power) * weight  # NaN kept
                    buf[{sq} + i] += gi * gi * weight
    # the lanes' sums added in lane order, their peaks maximised (NaN as soon as one is NaN)
    for j in range({n}):
        total = 0.0
        top = 0.0
        for b in range({block}):
            total += buf[{wa} + j * {block} + b]
            value = buf[{pk} + j * {block} + b]
            if value > top or value != value:
                top = value
        work[p, j] = total * scale
        peak[p, j] = top
        if full:
            total = 0.0
            squares = 0.0
            for b in range({block}):
                total += buf[{wp} + j * {block} + b]
                squares += buf[{sq} + j * {block} + b]
            positive[p, j] = total * scale
            squared[p, j] = squares * scale
"""
    walker = f"""\
@njit(fastmath={{"contract"}}, error_model="numpy", cache=True)
def _walk(q, qd, qdd, weights, dt, sampled, full, keep, scale, p, work, positive, squared, peak,
          out):
{walk}
"""
    driver = f"""\
@njit(fastmath=False, error_model="numpy", cache=True, nogil=True)
def walk(q, qd, qdd, weights, dt, sampled, full, out):
    n_traj = q.shape[0]
    work = np.empty((n_traj, {n}))
    peak = np.empty((n_traj, {n}))
    rows = n_traj if full else 0
    positive = np.empty((rows, {n}))
    squared = np.empty((rows, {n}))
    keep = out.shape[0] > 0
    scale = dt if sampled else 1.0
    for p in range(n_traj):
        _walk(q, qd, qdd, weights, dt, sampled, full, keep, scale, p, work, positive, squared,
              peak, out)
    return work, positive, squared, peak
"""
    drivers = [walker, driver]
    header = f"""\
\"\"\"A spatial arm's kernel, generated by search.dynamics.spatial_kernels (the arm's
physics only, not its name: arms that differ by name share it).\"\"\"
import numpy as np
from numba import njit


@njit(fastmath=False, error_model="numpy", cache=True)
def _sincos_block(buf):
    for i in range({n * block}):
        x = buf[{rows["q"]} + i]
{sincos_source("x", "sv", "cv", " " * 8)}
        buf[{rows["s"]} + i] = sv
        buf[{rows["c"]} + i] = cv
    for i in range({n * block}):  # apart: a call in the loop above would stop its vectorising
        x = buf[{rows["q"]} + i]
        if not abs(x) < {limit!r}:  # beyond the reduction's range, inf, NaN: libm
            buf[{rows["s"]} + i] = np.sin(x)
            buf[{rows["c"]} + i] = np.cos(x)


@njit(fastmath={{"contract"}}, error_model="numpy", cache=True)
def _body(buf):
    for b in range({block}):
{_indent(reads, "        ")}
{_indent(body_source(arm), "        ")}
{_indent(writes, "        ")}


"""
    return header + "\n\n".join(drivers)


class Kernels:
    """An arm's compiled driver ``walk(q, qd, qdd, weights, dt, sampled, full, out) -> (work,
    positive, squared, peak)``, a numba dispatcher compiled on its first call (or loaded from
    numba's on-disk cache), which releases the GIL:

    * sampled: q (P, N + 1, J) is differenced (qd, qdd unused, pass q); dt the step in s; the
      sums over k = 0..N-2 times dt;
    * not sampled: exact states (P, S, J) with weights (1, S) or (P, S) in s (dt unused);
    * full: False skips positive and squared (returned (0, J));
    * out: (P, S, J) receives the torques (Nm), or (0, 0, 0) for none.
    """

    def __init__(self, module, source: str):
        self.source = source
        self.module = module
        self.walk = module.walk


def _cache_directory() -> Path:
    """Where the generated kernel modules are written (numba caches their machine code beside
    them, in __pycache__): numba's cache directory if set, else the user's cache directory,
    else the temporary directory."""
    import numba

    if numba.config.CACHE_DIR:
        return Path(numba.config.CACHE_DIR) / "search_spatial_kernels"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "search" / "spatial_kernels"


def _write_module(source: str) -> Path:
    """The generated source as a file named by its hash (so a file never changes once written,
    and numba's cache, keyed by file and time stamp, stays valid); written atomically."""
    name = "spatial_" + hashlib.sha256(source.encode()).hexdigest()[:24]
    for directory in (_cache_directory(), Path(tempfile.gettempdir()) / "search_spatial_kernels"):
        path = directory / f"{name}.py"
        try:
            if not path.exists():
                directory.mkdir(parents=True, exist_ok=True)
                handle, temporary = tempfile.mkstemp(dir=directory, suffix=".tmp")
                with os.fdopen(handle, "w") as stream:
                    stream.write(source)
                os.replace(temporary, path)
            return path
        except OSError:
            continue
    raise OSError("no writable directory for the spatial kernels")


@functools.lru_cache(maxsize=16)
def compiled(arm: SpatialArm) -> Kernels:
    """``arm``'s kernels: generated, written to a module file (numba's on-disk cache then serves
    later processes) and imported, once per arm and process."""
    _require_numba()
    source = kernel_source(arm)
    path = _write_module(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # numba's cache finds the module's globals by its name
    spec.loader.exec_module(module)
    return Kernels(module, source)


#: What a first compile of an arm's kernel costs, as the message announcing it says (5-10 s on
#: the 6- and 7-joint arms of configs/robots, measured cold; later processes load it in ~0.1 s).
COMPILE_SECONDS = 10


def kernel_cached(arm: SpatialArm) -> bool:
    """Whether ``arm``'s kernel is at hand without compiling: compiled in this process, or its
    machine code in numba's on-disk cache (an index file beside the generated module)."""
    walk = compiled(arm).walk
    if walk.signatures:
        return True
    try:
        return Path(walk._cache._cache_file._index_path).exists()  # numba's cache layout
    except AttributeError:  # another numba: assume the worst, a compile
        return False


def prepare(arm: SpatialArm, say: Callable[[str], None] | None = None) -> None:
    """Compile (or load from numba's on-disk cache) ``arm``'s kernel now, so that a first
    compile, seconds long, is not a silent pause inside the first evaluation; ``say`` (one
    progress line, None: silent) is told what is happening when the kernel must be compiled.
    Without numba, nothing (the evaluators then take the numpy path).
    """
    if not closed_form_kernels.numba_available():
        return
    if say is not None and not kernel_cached(arm):
        say(f"compiling the dynamics of {arm.name} (first use, ~{COMPILE_SECONDS} s)...")
    evaluate_rne_fused(np.zeros((1, 3, arm.n_joints)), 1.0, arm, threads=1)


def _require_numba() -> None:
    if not closed_form_kernels.numba_available():
        raise ImportError("search.dynamics.spatial_kernels needs numba (pip install numba); "
                          "search.dynamics.spatial computes the same without it")


_NO_WEIGHTS = np.ones((1, 1))
_NO_WEIGHTS.flags.writeable = False
_NO_OUTPUT = np.empty((0, 0, 0))


#: The threads that run chunks of trajectories, and the process that started them (a forked
#: child starts its own).
_POOL: ThreadPoolExecutor | None = None
_POOL_PID: int | None = None


def _thread_count(threads: int | None) -> int:
    """The threads of a call: ``threads``, or numba's current setting for None (as
    :func:`search.dynamics.closed_form_kernels.run_kernel`); a ValueError out of range."""
    import numba

    if threads is not None and not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"threads must be in 1..{numba.config.NUMBA_NUM_THREADS}, got {threads}")
    return int(numba.get_num_threads() if threads is None else threads)


def _pool() -> ThreadPoolExecutor:
    global _POOL, _POOL_PID
    if _POOL is None or _POOL_PID != os.getpid():
        import numba

        _POOL = ThreadPoolExecutor(max_workers=numba.config.NUMBA_NUM_THREADS,
                                   thread_name_prefix="spatial-kernel")
        _POOL_PID = os.getpid()
    return _POOL


def _walk(arm: SpatialArm, q, qd, qdd, weights, dt: float, sampled: bool, full: bool,
          out: np.ndarray, threads: int | None) -> tuple:
    """The arm's walker on all trajectories: on the calling thread, or on ``threads`` threads
    each taking a contiguous chunk of trajectories (the compiled walker releases the GIL). Each
    trajectory is computed alone, in the same order, whatever the chunks: the same bits on any
    number of threads. Python threads rather than numba's parallel loops: one compiled driver
    per arm (the parallel one doubled the compile time) and no OpenMP pool to break on fork."""
    walk = compiled(arm).walk
    n_traj = q.shape[0]
    count = min(_thread_count(threads), n_traj)

    def chunk(begin: int, end: int) -> tuple:
        shared = weights.shape[0] == 1
        return walk(q[begin:end], qd[begin:end], qdd[begin:end],
                    weights if shared else weights[begin:end], float(dt), bool(sampled),
                    bool(full), out[begin:end] if out.shape[0] else out)

    if count <= 1:
        return chunk(0, n_traj)
    if not walk.signatures:  # compile (or load) once, on this thread, before the others call
        chunk(0, 0)
    bounds = np.linspace(0, n_traj, count + 1).round().astype(int)
    futures = [_pool().submit(chunk, begin, end) for begin, end in zip(bounds[:-1], bounds[1:])]
    parts = [future.result() for future in futures]
    return tuple(np.concatenate([part[k] for part in parts]) for k in range(4))


def _sampled(q: np.ndarray, dt: float, arm: SpatialArm, threads: int | None, full: bool):
    q = closed_form_kernels.read_only(trajectory_batch(q, arm.n_joints))
    return _walk(arm, q, q, q, _NO_WEIGHTS, dt, True, full, _NO_OUTPUT, threads)


def measures_fused(q: np.ndarray, dt: float, arm: SpatialArm,
                   threads: int | None = None) -> Measures:
    """Every energy measure of a batch of trajectories of a spatial arm, fused (numba).

    The contract of :func:`search.dynamics.rne_kernels.measures_fused`: q (P, N + 1, J) in rad
    (or (N + 1, J), P = 1), uniform step dt in s, the paper's forward differences (numpy's
    operations, the same bits), torques at k = 0..N-2, the four measures (P, J). Agrees with
    :func:`search.dynamics.rne.measures_rne` (numpy, :mod:`search.dynamics.spatial`) to ~1e-15
    relative; the results do not depend on ``threads`` (None keeps numba's setting, 1 runs on
    the calling thread without numba's pool).

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes or threads out of range.
    """
    return Measures(*_sampled(q, dt, arm, threads, full=True))


def evaluate_rne_fused(q: np.ndarray, dt: float, arm: SpatialArm,
                       threads: int | None = None) -> Evaluation:
    """Work (J) and peak torques (Nm), each (P, J): :func:`measures_fused`'s two."""
    work, _, _, peak = _sampled(q, dt, arm, threads, full=False)
    return Evaluation(work=work, peak_torque=peak)


def _states(q, qd, qdd, arm: SpatialArm) -> tuple:
    read_only = closed_form_kernels.read_only
    q, qd, qdd = closed_form_kernels.check_states(q, qd, qdd, arm.n_joints)
    return read_only(q), read_only(qd), read_only(qdd)


def evaluate_states_rne_fused(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                              dt_or_weights: float | np.ndarray, arm: SpatialArm,
                              threads: int | None = None) -> Evaluation:
    """Work and peak torques of a spatial arm from exact states at quadrature nodes (numba).

    The contract of :func:`search.dynamics.rne_kernels.evaluate_states_rne_fused`: q, qd, qdd
    (P, S, J) in rad, rad/s, rad/s^2; weights in s, (S,) or (P, S), or a step dt (the trapezoid
    rule); W_i = sum_s w_s |Gamma_i qd_i| (summed lane by lane, see the module docstring),
    peak_i = max_s |Gamma_i| over all nodes. Agrees with :func:`search.dynamics.quadrature.evaluate_states_numpy` to ~1e-15
    relative; the results do not depend on ``threads``.

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes or threads out of range.
    """
    q, qd, qdd = _states(q, qd, qdd, arm)
    weights = closed_form_kernels.node_weights(dt_or_weights, q.shape[0], q.shape[1])
    work, _, _, peak = _walk(arm, q, qd, qdd, closed_form_kernels.read_only(weights), 1.0,
                             False, False, _NO_OUTPUT, threads)
    return Evaluation(work=work, peak_torque=peak)


def evaluate_states_with_torques(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                                 dt_or_weights: float | np.ndarray, arm: SpatialArm,
                                 threads: int | None = None) -> tuple[Evaluation, np.ndarray]:
    """:func:`evaluate_states_rne_fused` and, from the same pass, the torques at the nodes.

    Returns:
        (the evaluation, the same bits as :func:`evaluate_states_rne_fused`'s; the torques
        Gamma in Nm, (P, S, J), whose weighted |Gamma qd| the work sums), for the node values
        of gradient-based steps (:meth:`search.problem.problem.Problem.evaluate_with_nodes`).

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes or threads out of range.
    """
    q, qd, qdd = _states(q, qd, qdd, arm)
    weights = closed_form_kernels.node_weights(dt_or_weights, q.shape[0], q.shape[1])
    out = np.empty(q.shape)
    work, _, _, peak = _walk(arm, q, qd, qdd, closed_form_kernels.read_only(weights), 1.0,
                             False, False, out, threads)
    return Evaluation(work=work, peak_torque=peak), out


def torques_fused(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, arm: SpatialArm,
                  threads: int | None = None) -> np.ndarray:
    """Joint torques Gamma (Nm), (P, S, J), of states q, qd, qdd (P, S, J) (rad, rad/s,
    rad/s^2), by the compiled recursion: :func:`search.dynamics.spatial.inverse_dynamics` to
    ~1e-15 relative."""
    q, qd, qdd = _states(q, qd, qdd, arm)
    out = np.empty(q.shape)
    weights = closed_form_kernels.read_only(np.zeros((1, q.shape[1])))
    _walk(arm, q, qd, qdd, weights, 1.0, False, False, out, threads)
    return out


def mass_matrix_fused(q: np.ndarray, arm: SpatialArm, threads: int | None = None) -> np.ndarray:
    """The joint-space inertia matrix A(q) in kg m^2, (..., J, J), of angles q (..., J) in rad,
    by the compiled recursion: column j is the torque of a unit acceleration of joint j at rest,
    less the torque holding the arm at rest (gravity's, which the kernel includes; none without
    it). :func:`search.dynamics.spatial.mass_matrix` to ~1e-15 relative (plus gravity's torques
    times machine epsilon, absolute), some 50x faster on the UR5; made exactly symmetric."""
    q = np.asarray(q, dtype=float)
    n_joints = arm.n_joints
    if q.shape[-1:] != (n_joints,):
        raise ValueError(f"q must have shape (..., {n_joints}), got {q.shape}")
    shape = q.shape[:-1]
    flat = q.reshape(1, -1, n_joints)
    runs = n_joints + 1 if arm.has_gravity else n_joints
    angles = np.ascontiguousarray(np.broadcast_to(flat, (runs,) + flat.shape[1:]))
    accelerations = np.zeros_like(angles)
    for j in range(n_joints):
        accelerations[j, :, j] = 1.0
    torques = torques_fused(angles, np.zeros_like(angles), accelerations, arm, threads)
    columns = torques[:n_joints] - torques[n_joints] if arm.has_gravity else torques
    matrix = columns.transpose(1, 2, 0)      # [sample, i, j] = Gamma_i of a unit qdd_j
    matrix = 0.5 * (matrix + matrix.transpose(0, 2, 1))
    return matrix.reshape(shape + (n_joints, n_joints))
