"""Compiled (numba) kernels of the simulator's per-step work; optional, bit-identical.

Buoyancy and drag (:func:`corner_powers`, :func:`forces`), the ridge hardening update
(:func:`ridge_yield`), one IMU output sample (:func:`imu_sample`) and the divergence
check (:func:`all_finite`).  Each repeats the numpy form's arithmetic in numpy's order of
operations, so the traces are bit-identical with and without numba.

:class:`paddysim.physics.hydrodynamics.Hydrodynamics` runs the same arithmetic in about 70 numpy
calls on ~20 boxes, where numpy's per-call overhead is most of the cost.  These kernels
do the element-wise work in two compiled loops and leave the three small matrix products
whose summation order belongs to the BLAS library (the closed form's sums over the 8
corner subsets and the per-body aggregation) to numpy, so the result is **bit-identical**
to the numpy form: every other operation is written out in the order numpy performs it
(``einsum("nij,nj->ni")`` adds the terms of a 3-long row as ``(x0 + x2) + x1``,
``einsum("nji,nj->ni")`` as ``(x0 + x1) + x2``; ``sum`` of a 1-D array is numpy's
pairwise sum; a reduction starts from +0.0).  ``tests/test_kernels.py`` checks the
identity on recorded states and whole trials.

numba is an optional dependency (``pip install paddysim[fast]``); without it, or with
the environment variable ``PADDYSIM_COMPILED=0``, :data:`AVAILABLE` is False and the
numpy form runs.  Frames: world.  Units: SI.
"""

from __future__ import annotations

import math
import os

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]

#: Environment variable that disables the compiled kernels when set to ``0``.
ENV_SWITCH = "PADDYSIM_COMPILED"
#: Most boxes the compiled path takes: numpy's pairwise sum is one unrolled block up to
#: 128 terms (and recursive above, not reproduced here).
MAX_BOXES = 128

try:  # pragma: no cover - depends on the environment
    import numba

    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    _HAVE_NUMBA = False

#: True when the compiled kernels can be used (numba importable and not disabled).
AVAILABLE = _HAVE_NUMBA and os.environ.get(ENV_SWITCH, "1") != "0"


def _jit(fn):  # type: ignore[no-untyped-def]
    """numba's nopython jit, cached on disk; the plain function without numba."""
    if not _HAVE_NUMBA:
        return fn
    return numba.njit(cache=True, nogil=True, fastmath=False)(fn)


@_jit
def _pairwise_sum(x: FloatArray, n: int) -> float:  # pragma: no cover - compiled
    """numpy's pairwise sum of ``x[:n]`` for ``n <= MAX_BOXES`` (``np.add.reduce``'s order:
    8 running sums, combined as a tree, then the remainder); not recursive, as numba's
    cache does not reload recursive functions reliably."""
    if n < 8:
        s = 0.0
        for i in range(n):
            s += x[i]
        return s
    r0, r1, r2, r3 = x[0], x[1], x[2], x[3]
    r4, r5, r6, r7 = x[4], x[5], x[6], x[7]
    i = 8
    while i < n - (n % 8):
        r0 += x[i]
        r1 += x[i + 1]
        r2 += x[i + 2]
        r3 += x[i + 3]
        r4 += x[i + 4]
        r5 += x[i + 5]
        r6 += x[i + 6]
        r7 += x[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += x[i]
        i += 1
    return res


@_jit
def corner_powers(
    geom_xmat: FloatArray,
    geom_xpos: FloatArray,
    geoms: IntArray,
    half: FloatArray,
    corner_rise: FloatArray,
    water_z: float,
    a_min: float,
    rot9: FloatArray,
    center: FloatArray,
    a: FloatArray,
    inv6a: FloatArray,
    p3: FloatArray,
    p4: FloatArray,
) -> None:  # pragma: no cover - compiled
    """First half of the closed form
    (:meth:`paddysim.physics.buoyancy.BoxSet.volume_and_centroid_into`).

    Gathers the boxes' rotation (world <- box, row-major) and centre (m, world) from
    MuJoCo's ``geom_xmat`` / ``geom_xpos`` into ``rot9`` / ``center``, and writes the
    clamped edge rises ``a``, ``1 / (6 a_x a_y a_z)`` and the 3rd and 4th powers of the
    corner depths ``p_S`` (m^3, m^4; (n, 8)).
    """
    n = geoms.size
    for i in range(n):
        g = geoms[i]
        for k in range(9):
            rot9[i, k] = geom_xmat[g, k]
        for k in range(3):
            center[i, k] = geom_xpos[g, k]
        t0 = max(abs(rot9[i, 6]), a_min)
        t1 = max(abs(rot9[i, 7]), a_min)
        t2 = max(abs(rot9[i, 8]), a_min)
        # np.maximum(|rz|, A_MIN): returns A_MIN only when |rz| < A_MIN (no NaN here)
        a[i, 0], a[i, 1], a[i, 2] = t0, t1, t2
        h0, h1, h2 = t0 * half[i, 0], t1 * half[i, 1], t2 * half[i, 2]
        dz = water_z - center[i, 2]
        for s in range(8):  # BLAS order of (n, 3) @ (3, 8): sequential from +0.0
            acc = 0.0
            acc += h0 * corner_rise[0, s]
            acc += h1 * corner_rise[1, s]
            acc += h2 * corner_rise[2, s]
            p = acc + dz
            if not p > 0.0:  # np.maximum(p, 0.0): 0.0 for p <= 0
                p = 0.0
            c = p * p
            c *= p
            p3[i, s] = c
            p4[i, s] = c * p
        t = 6.0 * t0
        t *= t1
        t *= t2
        inv6a[i] = 1.0 / t


@_jit
def forces(
    sums: FloatArray,
    g: FloatArray,
    a: FloatArray,
    inv6a: FloatArray,
    rot9: FloatArray,
    center: FloatArray,
    half: FloatArray,
    length: FloatArray,
    box_volume: FloatArray,
    full_volume: FloatArray,
    cvel: FloatArray,
    subtree_com: FloatArray,
    xipos: FloatArray,
    body_of_geom: IntArray,
    root: int,
    rho_g: float,
    half_rho_cd: float,
    linear_drag: float,
    neg_face_area_per_volume: FloatArray,
    buoy_z: FloatArray,
    fw: FloatArray,
    net: FloatArray,
) -> None:  # pragma: no cover - compiled
    """Second half: submerged volume, centroid, buoyancy and drag of each box.

    ``sums`` ((n, 4), the signed subset sums of ``p_S^3``) and ``g`` ((n,), of
    ``p_S^4``) come from numpy's matrix products.  Writes per geom the force (N, world,
    buoyancy + drag) and its torque about the geom's body's centre of mass (N m) into
    ``fw`` (n, 6), and the net buoyancy (0:3) and drag (3:6) into ``net`` (N, world).
    """
    n = body_of_geom.size
    sc0, sc1, sc2 = subtree_com[root, 0], subtree_com[root, 1], subtree_com[root, 2]
    d0 = 0.0
    d1 = 0.0
    d2 = 0.0
    for i in range(n):
        ia = inv6a[i]
        gg = g[i] * (0.25 * ia)
        volume = sums[i, 0] * ia
        inside = volume > 0.0 and volume < full_volume[i]
        if not volume > 0.0:
            volume = 0.0
        if volume > box_volume[i]:
            volume = box_volume[i]
        inv_v = 1.0 / volume if inside else 0.0
        off0 = 0.0
        off1 = 0.0
        off2 = 0.0
        for k in range(3):
            m = sums[i, 1 + k] * length[i, k]
            m *= ia
            m += gg / a[i, k]
            o = m * inv_v - (half[i, k] if inside else 0.0)
            o *= math.copysign(1.0, rot9[i, 6 + k])
            if k == 0:
                off0 = o
            elif k == 1:
                off1 = o
            else:
                off2 = o
        r = rot9[i]
        cx = center[i, 0] + (0.0 + ((r[0] * off0 + r[2] * off2) + r[1] * off1))
        cy = center[i, 1] + (0.0 + ((r[3] * off0 + r[5] * off2) + r[4] * off1))
        cz = center[i, 2] + (0.0 + ((r[6] * off0 + r[8] * off2) + r[7] * off1))
        bz = rho_g * volume
        buoy_z[i] = bz
        # velocity of the centre of buoyancy: cvel [rot, lin] about the root subtree com
        b = body_of_geom[i]
        w0, w1, w2 = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        r0, r1, r2 = cx - sc0, cy - sc1, cz - sc2
        v0 = cvel[b, 3] + (w1 * r2 - w2 * r1)
        v1 = cvel[b, 4] + (w2 * r0 - w0 * r2)
        v2 = cvel[b, 5] + (w0 * r1 - w1 * r0)
        # R^T v (box frame), drag per box axis, back to world
        q0 = ((0.0 + r[0] * v0) + r[3] * v1) + r[6] * v2
        q1 = ((0.0 + r[1] * v0) + r[4] * v1) + r[7] * v2
        q2 = ((0.0 + r[2] * v0) + r[5] * v1) + r[8] * v2
        f0 = abs(q0) * half_rho_cd
        f0 += linear_drag
        f0 *= q0
        f0 *= neg_face_area_per_volume[i, 0] * volume
        f1 = abs(q1) * half_rho_cd
        f1 += linear_drag
        f1 *= q1
        f1 *= neg_face_area_per_volume[i, 1] * volume
        f2 = abs(q2) * half_rho_cd
        f2 += linear_drag
        f2 *= q2
        f2 *= neg_face_area_per_volume[i, 2] * volume
        e0 = 0.0 + ((r[0] * f0 + r[2] * f2) + r[1] * f1)
        e1 = 0.0 + ((r[3] * f0 + r[5] * f2) + r[4] * f1)
        e2 = 0.0 + ((r[6] * f0 + r[8] * f2) + r[7] * f1)
        d0 += e0
        d1 += e1
        d2 += e2
        e2 += bz
        fw[i, 0], fw[i, 1], fw[i, 2] = e0, e1, e2
        x0 = cx - xipos[b, 0]
        x1 = cy - xipos[b, 1]
        x2 = cz - xipos[b, 2]
        fw[i, 3] = x1 * e2 - x2 * e1
        fw[i, 4] = x2 * e0 - x0 * e2
        fw[i, 5] = x0 * e1 - x1 * e0
    net[0] = 0.0
    net[1] = 0.0
    net[2] = _pairwise_sum(buoy_z, n)
    net[3], net[4], net[5] = d0, d1, d2


@_jit
def ridge_yield(
    plastic: FloatArray,
    plastic_adr: IntArray,
    qpos_spring: FloatArray,
    yield0: FloatArray,
    scale: float,
    rate: FloatArray,
    joints: IntArray,
    springyield: FloatArray,
) -> None:  # pragma: no cover - compiled
    """:meth:`paddysim.physics.ridge.RidgeState.update_hardening`: ``springyield[j] = yield0 *
    scale * (1 + rate * |plastic - qpos_spring|)`` per ridge joint, m (same order)."""
    for i in range(joints.size):
        p = abs(plastic[plastic_adr[i]] - qpos_spring[i])
        springyield[joints[i]] = (yield0[i] * scale) * (1.0 + rate[i] * p)


@_jit
def imu_sample(
    x: FloatArray,
    zi: FloatArray,
    b: FloatArray,
    a: FloatArray,
    draws: FloatArray,
    draw_std: FloatArray,
    walk: FloatArray,
    quat: FloatArray,
    lsb: FloatArray,
    full_scale: FloatArray,
    quantise: bool,
    adc_half_range: float,
    meas: FloatArray,
) -> None:  # pragma: no cover - compiled
    """One output sample of :class:`paddysim.physics.imu.ImuModel` (``push_block``), in place.

    Runs scipy's ``lfilter`` recursion (direct form II transposed, its order of
    operations) over the block's (k, 6) inputs ``x`` [accel m/s^2, gyro rad/s] with the
    state ``zi`` (order, 6), advances the bias random walk ``walk`` (9,) by the drawn
    standard normals ``draws`` (18,) scaled by ``draw_std``, adds the white noise and the
    true roll, pitch, yaw of ``quat`` (w, x, y, z), wraps, clamps, and saturates and
    quantises (``quantise``) into ``meas`` (9,) [accel, gyro, angles rad].
    """
    n, c = x.shape
    order = zi.shape[0]
    for j in range(c):
        yn = 0.0
        for t in range(n):
            xn = x[t, j]
            yn = zi[0, j] + b[0] * xn
            for k in range(order - 1):
                zi[k, j] = zi[k + 1, j] + xn * b[k + 1] - yn * a[k + 1]
            zi[order - 1, j] = xn * b[order] - yn * a[order]
        meas[j] = yn  # the block's last filtered value
    nch = walk.size
    for i in range(nch):
        walk[i] = walk[i] + draws[nch + i] * draw_std[nch + i]
    w, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    ww, xx, yy, zz = w * w, qx * qx, qy * qy, qz * qz
    roll = math.atan2(2.0 * (w * qx + qy * qz), ww - xx - yy + zz)
    sin_pitch = 2.0 * (w * qy - qz * qx) / (ww + xx + yy + zz)
    if sin_pitch < -1.0:
        sin_pitch = -1.0
    if sin_pitch > 1.0:
        sin_pitch = 1.0
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2.0 * (w * qz + qx * qy), ww + xx - yy - zz)
    for i in range(nch):
        e = walk[i] + draws[i] * draw_std[i]
        if i < c:
            e += meas[i]
        elif i == c:
            e += roll
        elif i == c + 1:
            e += pitch
        else:
            e += yaw
        meas[i] = e
    two_pi = 2.0 * math.pi
    meas[c] = (meas[c] + math.pi) % two_pi - math.pi
    meas[c + 2] = (meas[c + 2] + math.pi) % two_pi - math.pi
    half_pi = 0.5 * math.pi
    if meas[c + 1] < -half_pi:
        meas[c + 1] = -half_pi
    if meas[c + 1] > half_pi:
        meas[c + 1] = half_pi
    for i in range(nch):
        if quantise:
            counts = np.rint(meas[i] / lsb[i])
            if counts < -adc_half_range:
                counts = -adc_half_range
            if counts > adc_half_range - 1.0:
                counts = adc_half_range - 1.0
            meas[i] = counts * lsb[i]
        else:
            v = meas[i]
            if v < -full_scale[i]:
                v = -full_scale[i]
            if v > full_scale[i]:
                v = full_scale[i]
            meas[i] = v


@_jit
def all_finite(x: FloatArray) -> bool:  # pragma: no cover - compiled
    """True when every element of the 1-D array ``x`` is finite."""
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@_jit
def imu_inputs(
    raw: FloatArray,
    vel_col: int,
    gyro_col: int,
    rot9: FloatArray,
    prev_vel: FloatArray,
    gravity: FloatArray,
    block: float,
    first: bool,
    x: FloatArray,
) -> None:  # pragma: no cover - compiled
    """The IMU model's inputs of one sample's blocks, as :meth:`Simulator._advance` forms them.

    Per block b: the block-mean specific force in the sensor frame,
    ``R_b^T ((v_b - v_{b-1}) / block - g)`` (m/s^2; v the sensor site's world velocity
    in ``raw[:, vel_col:vel_col + 3]``, ``v_{-1} = prev_vel``, zero acceleration for the
    reset sample), and the gyro reading ``raw[:, gyro_col:gyro_col + 3]`` (rad/s), into
    ``x`` (nb, 6); ``prev_vel`` becomes the last block's velocity.  Order of operations as
    numpy's (``einsum("nji,nj->ni")`` sums its 3 terms in order from +0.0).
    """
    nb = raw.shape[0]
    p0, p1, p2 = prev_vel[0], prev_vel[1], prev_vel[2]
    for b in range(nb):
        v0, v1, v2 = raw[b, vel_col], raw[b, vel_col + 1], raw[b, vel_col + 2]
        if first:
            a0 = a1 = a2 = 0.0
        else:
            a0 = (v0 - p0) / block
            a1 = (v1 - p1) / block
            a2 = (v2 - p2) / block
        d0, d1, d2 = a0 - gravity[0], a1 - gravity[1], a2 - gravity[2]
        r = rot9[b]
        x[b, 0] = ((0.0 + r[0] * d0) + r[3] * d1) + r[6] * d2
        x[b, 1] = ((0.0 + r[1] * d0) + r[4] * d1) + r[7] * d2
        x[b, 2] = ((0.0 + r[2] * d0) + r[5] * d1) + r[8] * d2
        for k in range(3):
            x[b, 3 + k] = raw[b, gyro_col + k]
        p0, p1, p2 = v0, v1, v2
    prev_vel[0], prev_vel[1], prev_vel[2] = p0, p1, p2
