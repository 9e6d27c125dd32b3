"""PD targets from exp-map actions, compiled world by world (numba, single-threaded).

:func:`targets_kernel` computes what :meth:`repho_ros.sim.env.TrackingEnv._targets_numpy` computes
with :func:`repho_ros.sim.hinges.exp_map` and :meth:`HingeMap.matrices_to_hinges` (the reference it
is tested against): per hinged joint j, ``delta = exp(action_scale * a_j)``; residual actions turn
``R_ref,j @ delta`` into hinge angles ``q_ref + wrap(euler(R_ref delta) - euler(R_ref))``, otherwise
``delta`` alone; the result is clipped to the actuator range.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from repho_ros.data.rotations import wrap_angle
from repho_ros.sim.hinges import joint_order


def hinge_orders(hinge_map) -> tuple[np.ndarray, np.ndarray]:
    """Axis indices (J, 3) int64 of each hinged joint's order (e.g. ``xzy`` -> 0, 2, 1) and the
    Tait-Bryan parity (J,) of that order (+1 when the middle axis follows the first cyclically)."""
    axes = np.array([["xyz".index(c) for c in joint_order(j)] for j in hinge_map.joints], np.int64).reshape(-1, 3)
    return axes, np.where((axes[:, 1] - axes[:, 0]) % 3 == 1, 1.0, -1.0)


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
