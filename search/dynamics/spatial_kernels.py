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
* **Measures in sample order.** The running sums (absolute work, positive work, squared
  torque) and maxima (peak torque) are then taken over the block's samples one by one, in
  sample order, as :mod:`search.dynamics.rne_kernels` does. No (P, N, J) temporary: the scratch
  is a few kB per trajectory.

Trajectories are spread over threads with ``numba.prange``, each computed by one thread in
sample order, so the results do not depend on the thread count (bit for bit); ``threads=1`` (or
a process forked from one that started numba's pool) runs the serial kernel, as
:func:`search.dynamics.closed_form_kernels.run_kernel` does.

Compilation: numba's on-disk cache does not serve exec'd source, so each process compiles an
arm's kernels on their first call (about 2-4 s per driver on this machine, the 6-joint UR5:
``search bench`` prints it); later calls with the same arm reuse them.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from search.dynamics import closed_form_kernels
from search.dynamics.evaluation import Evaluation, trajectory_batch
from search.dynamics.measures import Measures
from search.dynamics.spatial import SpatialArm, link_inertials

#: Samples per block: the length of the vectorised loops. The scratch is (6 J + J) x BLOCK doubles.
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
    torques, each J rows of BLOCK; then J rows of BLOCK + 1 velocities (sampled paths)."""
    rows = {}
    for k, name in enumerate(("q", "s", "c", "d", "a", "g")):
        rows[name] = k * n_joints * BLOCK
    rows["v"] = 6 * n_joints * BLOCK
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
    """The Python source of ``arm``'s kernels (see the module docstring), to exec with np, njit,
    prange and the helpers of :mod:`search.dynamics.closed_form_kernels` in scope."""
    n = arm.n_joints
    rows = _layout(n)
    block = BLOCK
    joints = range(n)

    def row(name: str, j: int, lane: str = "b") -> str:
        return f"buf[{rows[name] + j * block} + {lane}]"

    def vrow(j: int, lane: str) -> str:
        return f"buf[{rows['v'] + j * (block + 1)} + {lane}]"

    reads = "\n".join(f"s{j} = {row('s', j)}\nc{j} = {row('c', j)}\nd{j} = {row('d', j)}\n"
                      f"a{j} = {row('a', j)}" for j in joints)
    writes = "\n".join(f"{row('g', j)} = g{j}" for j in joints)
    sincos = "\n".join(
        f"    for b in range({block}):\n        x = {row('q', j)}\n"
        f"{sincos_source('x', 'sv', 'cv', ' ' * 8)}\n"
        f"        {row('s', j)} = sv\n        {row('c', j)} = cv"
        for j in joints)
    fixup = "\n".join(
        f"        x = {row('q', j)}\n        if not abs(x) < {closed_form_kernels._REDUCE_LIMIT!r}:\n"
        f"            {row('s', j)} = np.sin(x)\n            {row('c', j)} = np.cos(x)"
        for j in joints)
    sums = ", ".join(f"wa{j}, wp{j}, sq{j}, pk{j}" for j in joints)
    zeros = ", ".join("0.0" for _ in range(4 * n))
    accumulate = "\n".join(
        f"            wa{j}, wp{j}, sq{j}, pk{j} = _accumulate(wa{j}, wp{j}, sq{j}, pk{j}, "
        f"{row('g', j)}, {row('d', j)}, full)" for j in joints)
    accumulate_node = "\n".join(
        f"            wa{j}, pk{j} = _weighted_work_peak(wa{j}, pk{j}, {row('g', j)}, "
        f"{row('d', j)}, weight)" for j in joints)
    store = "\n".join(
        f"    work[p, {j}] = wa{j} * dt\n    peak[p, {j}] = pk{j}\n"
        f"    if full:\n        positive[p, {j}] = wp{j} * dt\n        squared[p, {j}] = sq{j} * dt"
        for j in joints)
    store_states = "\n".join(f"    work[p, {j}] = wa{j}\n    peak[p, {j}] = pk{j}" for j in joints)
    fill_sampled = "\n".join(
        f"    for b in range(nb + 1):\n"
        f"        {vrow(j, 'b')} = (x[k0 + b + 1, {j}] - x[k0 + b, {j}]) / dt\n"
        f"    for b in range(nb):\n"
        f"        {row('q', j)} = x[k0 + b, {j}]\n"
        f"        {row('d', j)} = {vrow(j, 'b')}\n"
        f"        {row('a', j)} = ({vrow(j, 'b + 1')} - {vrow(j, 'b')}) / dt"
        for j in joints)
    fill_states = "\n".join(
        f"    for b in range(nb):\n"
        f"        {row('q', j)} = x[k0 + b, {j}]\n"
        f"        {row('d', j)} = v[k0 + b, {j}]\n"
        f"        {row('a', j)} = u[k0 + b, {j}]"
        for j in joints)
    copy_out = "\n".join(f"            out[p, k0 + b, {j}] = {row('g', j)}" for j in joints)
    return f'''\
@njit(fastmath=False, error_model="numpy")
def _sincos_block(buf):
{sincos}
    for b in range({block}):
{fixup}


@njit(fastmath={{"contract"}}, error_model="numpy")
def _body(buf):
    for b in range({block}):
{_indent(reads, "        ")}
{_indent(body_source(arm), "        ")}
{_indent(writes, "        ")}


@njit(fastmath=False, error_model="numpy")
def _block(buf):
    _sincos_block(buf)
    _body(buf)


@njit(fastmath=False, error_model="numpy")
def _fill_sampled(x, k0, nb, dt, buf):
{fill_sampled}


@njit(fastmath=False, error_model="numpy")
def _fill_states(x, v, u, k0, nb, buf):
{fill_states}


@njit(fastmath=False, error_model="numpy")
def _walk(q, p, dt, full, work, positive, squared, peak):
    x = q[p]
    buf = np.zeros({rows["size"]})
    n_samples = x.shape[0] - 2
    {sums} = {zeros}
    for k0 in range(0, n_samples, {block}):
        nb = min({block}, n_samples - k0)
        _fill_sampled(x, k0, nb, dt, buf)
        _block(buf)
        for b in range(nb):
{accumulate}
{store}


@njit(fastmath=False, error_model="numpy")
def _walk_states(q, qd, qdd, weights, p, work, peak):
    x, v, u = q[p], qd[p], qdd[p]
    w = weights[0] if weights.shape[0] == 1 else weights[p]
    buf = np.zeros({rows["size"]})
    n_nodes = x.shape[0]
    {sums} = {zeros}
    for k0 in range(0, n_nodes, {block}):
        nb = min({block}, n_nodes - k0)
        _fill_states(x, v, u, k0, nb, buf)
        _block(buf)
        for b in range(nb):
            weight = w[k0 + b]
{accumulate_node}
{store_states}


@njit(fastmath=False, error_model="numpy")
def _walk_torques(q, qd, qdd, p, out):
    x, v, u = q[p], qd[p], qdd[p]
    buf = np.zeros({rows["size"]})
    n_nodes = x.shape[0]
    for k0 in range(0, n_nodes, {block}):
        nb = min({block}, n_nodes - k0)
        _fill_states(x, v, u, k0, nb, buf)
        _block(buf)
        for b in range(nb):
{copy_out}


@njit(parallel=True, fastmath=False, error_model="numpy")
def measures_parallel(q, dt, full):
    n_traj = q.shape[0]
    work = np.empty((n_traj, {n}))
    peak = np.empty((n_traj, {n}))
    rows = n_traj if full else 0
    positive = np.empty((rows, {n}))
    squared = np.empty((rows, {n}))
    for row in prange(n_traj):
        _walk(q, np.int64(row), dt, full, work, positive, squared, peak)
    return work, positive, squared, peak


@njit(fastmath=False, error_model="numpy")
def measures_serial(q, dt, full):
    n_traj = q.shape[0]
    work = np.empty((n_traj, {n}))
    peak = np.empty((n_traj, {n}))
    rows = n_traj if full else 0
    positive = np.empty((rows, {n}))
    squared = np.empty((rows, {n}))
    for p in range(n_traj):
        _walk(q, p, dt, full, work, positive, squared, peak)
    return work, positive, squared, peak


@njit(parallel=True, fastmath=False, error_model="numpy")
def states_parallel(q, qd, qdd, weights):
    n_traj = q.shape[0]
    work = np.empty((n_traj, {n}))
    peak = np.empty((n_traj, {n}))
    for row in prange(n_traj):
        _walk_states(q, qd, qdd, weights, np.int64(row), work, peak)
    return work, peak


@njit(fastmath=False, error_model="numpy")
def states_serial(q, qd, qdd, weights):
    n_traj = q.shape[0]
    work = np.empty((n_traj, {n}))
    peak = np.empty((n_traj, {n}))
    for p in range(n_traj):
        _walk_states(q, qd, qdd, weights, p, work, peak)
    return work, peak


@njit(parallel=True, fastmath=False, error_model="numpy")
def torques_parallel(q, qd, qdd):
    out = np.empty(q.shape)
    for row in prange(q.shape[0]):
        _walk_torques(q, qd, qdd, np.int64(row), out)
    return out


@njit(fastmath=False, error_model="numpy")
def torques_serial(q, qd, qdd):
    out = np.empty(q.shape)
    for p in range(q.shape[0]):
        _walk_torques(q, qd, qdd, p, out)
    return out
'''


class Kernels:
    """An arm's compiled drivers (numba dispatchers, compiled on their first call):
    ``measures_parallel / measures_serial (q, dt, full)``, ``states_parallel / states_serial
    (q, qd, qdd, weights)``, ``torques_parallel / torques_serial (q, qd, qdd)``."""

    def __init__(self, namespace: dict, source: str):
        self.source = source
        for name in ("measures_parallel", "measures_serial", "states_parallel",
                     "states_serial", "torques_parallel", "torques_serial", "_body",
                     "_sincos_block"):
            setattr(self, name, namespace[name])


@functools.lru_cache(maxsize=16)
def compiled(arm: SpatialArm) -> Kernels:
    """``arm``'s kernels, generated and handed to numba once per arm and process."""
    _require_numba()
    from numba import njit, prange

    from search.dynamics.closed_form_kernels import _weighted_work_peak
    from search.dynamics.rne_kernels import _accumulate

    source = kernel_source(arm)
    namespace = {"np": np, "njit": njit, "prange": prange, "_accumulate": _accumulate,
                 "_weighted_work_peak": _weighted_work_peak, "math": math}
    exec(compile(source, f"<spatial kernel of {arm.name}>", "exec"), namespace)
    return Kernels(namespace, source)


def _require_numba() -> None:
    if not closed_form_kernels.numba_available():
        raise ImportError("search.dynamics.spatial_kernels needs numba (pip install numba); "
                          "search.dynamics.spatial computes the same without it")


def _run(q: np.ndarray, dt: float, arm: SpatialArm, threads: int | None, full: bool) -> tuple:
    kernels = compiled(arm)
    q = trajectory_batch(q, arm.n_joints)
    arguments = (closed_form_kernels.read_only(q), float(dt), bool(full))
    return closed_form_kernels.run_kernel(kernels.measures_parallel, kernels.measures_serial,
                                          arguments, threads)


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
    return Measures(*_run(q, dt, arm, threads, full=True))


def evaluate_rne_fused(q: np.ndarray, dt: float, arm: SpatialArm,
                       threads: int | None = None) -> Evaluation:
    """Work (J) and peak torques (Nm), each (P, J): :func:`measures_fused`'s two."""
    work, _, _, peak = _run(q, dt, arm, threads, full=False)
    return Evaluation(work=work, peak_torque=peak)


def evaluate_states_rne_fused(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                              dt_or_weights: float | np.ndarray, arm: SpatialArm,
                              threads: int | None = None) -> Evaluation:
    """Work and peak torques of a spatial arm from exact states at quadrature nodes (numba).

    The contract of :func:`search.dynamics.rne_kernels.evaluate_states_rne_fused`: q, qd, qdd
    (P, S, J) in rad, rad/s, rad/s^2; weights in s, (S,) or (P, S), or a step dt (the trapezoid
    rule); W_i = sum_s w_s |Gamma_i qd_i| in node order, peak_i = max_s |Gamma_i| over all
    nodes. Agrees with :func:`search.dynamics.quadrature.evaluate_states_numpy` to ~1e-15
    relative; the results do not depend on ``threads``.

    Raises:
        ImportError: numba is not installed.
        ValueError: bad shapes or threads out of range.
    """
    kernels = compiled(arm)
    q, qd, qdd = closed_form_kernels.check_states(q, qd, qdd, arm.n_joints)
    weights = closed_form_kernels.node_weights(dt_or_weights, q.shape[0], q.shape[1])
    read_only = closed_form_kernels.read_only
    arguments = (read_only(q), read_only(qd), read_only(qdd), read_only(weights))
    work, peak = closed_form_kernels.run_kernel(kernels.states_parallel, kernels.states_serial,
                                                arguments, threads)
    return Evaluation(work=work, peak_torque=peak)


def torques_fused(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, arm: SpatialArm,
                  threads: int | None = None) -> np.ndarray:
    """Joint torques Gamma (Nm), (P, S, J), of states q, qd, qdd (P, S, J) (rad, rad/s,
    rad/s^2), by the compiled recursion: :func:`search.dynamics.spatial.inverse_dynamics` to
    ~1e-15 relative."""
    kernels = compiled(arm)
    q, qd, qdd = closed_form_kernels.check_states(q, qd, qdd, arm.n_joints)
    read_only = closed_form_kernels.read_only
    return closed_form_kernels.run_kernel(kernels.torques_parallel, kernels.torques_serial,
                                          (read_only(q), read_only(qd), read_only(qdd)),
                                          threads)
