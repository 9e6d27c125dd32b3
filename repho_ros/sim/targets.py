"""PD targets from exp-map actions: the compiled kernel, its plain-numpy reference, and their inputs.

Per hinged joint j, ``delta = exp(action_scale * a_j)``; residual actions turn ``R_ref,j @ delta``
into hinge angles ``q_ref + wrap(euler(R_ref delta) - euler(R_ref))``, otherwise ``delta`` alone;
the reference's grip offsets are added and the result is clipped to the actuator range.
:func:`compiled_targets` runs :func:`targets_kernel` (numba, world by world, single-threaded);
:func:`numpy_targets` computes the same with :func:`repho_ros.sim.hinges.exp_map` and
:meth:`HingeMap.matrices_to_hinges` (the reference it is tested against).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from repho_ros.data.rotations import wrap_angle
from repho_ros.sim.hinges import exp_map, joint_order


def hinge_orders(hinge_map) -> tuple[np.ndarray, np.ndarray]:
    """Axis indices (J, 3) int64 of each hinged joint's order (e.g. ``xzy`` -> 0, 2, 1) and the
    Tait-Bryan parity (J,) of that order (+1 when the middle axis follows the first cyclically)."""
    axes = np.array([["xyz".index(c) for c in joint_order(j)] for j in hinge_map.joints], np.int64).reshape(-1, 3)
    return axes, np.where((axes[:, 1] - axes[:, 0]) % 3 == 1, 1.0, -1.0)


class TargetParams(NamedTuple):
    """The model and config side of the PD targets (one per environment; J hinged joints).

    hinge_axes (J, 3) int64 and hinge_parity (J,): each joint's Euler order, from :func:`hinge_orders`.
    ctrl_lo, ctrl_hi (3 J,): actuator range [rad]. action_scale: exp-map angle of one action unit
    [rad]. residual: act around the reference pose (else the action alone is the target rotation).
    """

    hinge_axes: np.ndarray
    hinge_parity: np.ndarray
    ctrl_lo: np.ndarray
    ctrl_hi: np.ndarray
    action_scale: float
    residual: bool

    @classmethod
    def build(cls, hoi, action_scale: float, residual: bool) -> TargetParams:
        axes, parity = hinge_orders(hoi.hinge_map)
        lo, hi = (np.ascontiguousarray(hoi.ctrl_range[:, i]) for i in (0, 1))
        return cls(axes, parity, lo, hi, float(action_scale), bool(residual))


class TargetTables(NamedTuple):
    """The reference side of the PD targets (T rows, J hinged joints), contiguous for the kernel.

    joint_rot (T, J, 3, 3): local rotation of each hinged joint. hinge_rad (T, 3 J): its hinge angles
    as stored [rad]; hinge_euler_rad (T, 3 J): the same re-decomposed from joint_rot [rad].
    grip_rad (T, 3 J): grip offsets added to the targets [rad]; has_grip: any of them is non-zero.
    """

    joint_rot: np.ndarray
    hinge_rad: np.ndarray
    hinge_euler_rad: np.ndarray
    grip_rad: np.ndarray
    has_grip: bool


def compiled_targets(params: TargetParams, ref: TargetTables, rows: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """PD targets (N, 3 J) [rad] of actions (N, 3 J) at reference rows (N,), grip added, clipped (compiled)."""
    out = np.empty_like(actions)
    targets_kernel(
        actions,
        params.action_scale,
        rows,
        ref.joint_rot,
        ref.hinge_rad,
        ref.hinge_euler_rad,
        params.hinge_axes,
        params.hinge_parity,
        params.residual,
        params.ctrl_lo,
        params.ctrl_hi,
        out,
    )
    if not ref.has_grip:
        return out
    out += ref.grip_rad[rows]
    return np.clip(out, params.ctrl_lo, params.ctrl_hi, out=out)


def numpy_targets(
    hinge_map, params: TargetParams, ref: TargetTables, rows: np.ndarray, actions: np.ndarray
) -> np.ndarray:
    """What :func:`compiled_targets` computes, in plain numpy (``hinge_map``: the model's HingeMap)."""
    delta = exp_map(actions.reshape(actions.shape[0], -1, 3) * params.action_scale)
    if params.residual:
        euler = hinge_map.matrices_to_hinges(ref.joint_rot[rows] @ delta)
        out = ref.hinge_rad[rows] + wrap_angle(euler - ref.hinge_euler_rad[rows])
    else:
        out = hinge_map.matrices_to_hinges(delta)
    if ref.has_grip:
        out += ref.grip_rad[rows]
    return np.clip(out, params.ctrl_lo, params.ctrl_hi, out=out)


#: :func:`~repho_ros.data.rotations.wrap_angle` compiled for the kernel (numba's float modulo takes the
#: divisor's sign, as numpy's does).
_wrap = njit(cache=True, inline="always")(wrap_angle)


@njit(cache=True)
def targets_kernel(actions, scale, rows, r_local, r_hinge, r_euler, axes, parity, residual, ctrl_lo, ctrl_hi, out):
    """Hinge targets ``out`` (N, 3 J) [rad] of actions (N, 3 J) (exp-map vectors, scaled by ``scale`` [rad]).

    rows (N,): reference row of each world; r_local (T, J, 3, 3) reference joint rotations, r_hinge and
    r_euler (T, 3 J) their hinge angles (as stored and as re-decomposed); axes (J, 3), parity (J,) from
    :func:`hinge_orders`; residual: act around the reference pose; ctrl_lo / ctrl_hi (3 J,) actuator range.
    """
    nw, nj = actions.shape[0], axes.shape[0]
    rot, m = np.empty((3, 3)), np.empty((3, 3))
    for n in range(nw):
        t = rows[n]
        for j in range(nj):
            x, y, z = actions[n, 3 * j] * scale, actions[n, 3 * j + 1] * scale, actions[n, 3 * j + 2] * scale
            th2 = x * x + y * y + z * z
            if th2 < 1e-12:
                a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
            else:
                th = np.sqrt(th2)
                a, b = np.sin(th) / th, (1.0 - np.cos(th)) / (th * th)
            bxy, bxz, byz = b * x * y, b * x * z, b * y * z
            rot[0, 0] = 1.0 - b * (y * y + z * z)
            rot[1, 1] = 1.0 - b * (x * x + z * z)
            rot[2, 2] = 1.0 - b * (x * x + y * y)
            rot[0, 1], rot[1, 0] = bxy - a * z, bxy + a * z
            rot[0, 2], rot[2, 0] = bxz + a * y, bxz - a * y
            rot[1, 2], rot[2, 1] = byz - a * x, byz + a * x
            if residual:
                for r in range(3):
                    for c in range(3):
                        m[r, c] = (
                            r_local[t, j, r, 0] * rot[0, c]
                            + r_local[t, j, r, 1] * rot[1, c]
                            + r_local[t, j, r, 2] * rot[2, c]
                        )
            else:
                m[:, :] = rot
            i, k, l = axes[j, 0], axes[j, 1], axes[j, 2]  # noqa: E741 - the Euler convention's axis indices i, k, l
            s = parity[j]
            ang = (
                np.arctan2(-s * m[k, l], m[l, l]),
                np.arcsin(min(max(s * m[i, l], -1.0), 1.0)),
                np.arctan2(-s * m[i, k], m[i, i]),
            )
            for e in range(3):
                h = 3 * j + e
                v = r_hinge[t, h] + _wrap(ang[e] - r_euler[t, h]) if residual else ang[e]
                out[n, h] = min(max(v, ctrl_lo[h]), ctrl_hi[h])
