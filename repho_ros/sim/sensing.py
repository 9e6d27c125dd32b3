"""What the environment reads from its worlds after a step or reset: kinematics, d_t, contacts.

:func:`sense` runs one compiled kernel per call (:func:`_sense_kernel`: the MjData gather, body-origin
velocities, nearest-surface vectors, hand distances and contact forces, world by world);
:func:`sense_numpy` is the plain-numpy reference it is tested against.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba import njit

from repho_ros.sim.kinematics import BodyState, SurfaceQuery, hand_columns, norm_last, state_from_fields
from repho_ros.sim.nearest import PointTree, scratch, surface_vector


@dataclass
class Sensed(BodyState):
    """Per-world quantities (leading dim N; J = observed joints): the :class:`BodyState` fields, then the
    sensing ones.

    body_pos (N, J, 3), body_rot (N, J, 3, 3), body_linvel / body_angvel (N, J, 3) of the observed
    joints (the key bodies are the first 22; the pelvis is first), obj_pos (N, 3),
    obj_rot (N, 3, 3), obj_linvel / obj_angvel (N, 3): world frame. d (N, J, 3): observed joint to
    nearest object point [m]. hand_dist (N, 2) [m]. hand_force_n (N, 2): hand-object net force norms
    [N]. c (N, 2): ``hand_force_n > contact_force_n``. force_sum_n (N,): left + right + rest-of-body
    force norms [N]. obj_on_floor (N,): 1 when the object touches the floor.
    """

    d: np.ndarray
    hand_dist: np.ndarray
    hand_force_n: np.ndarray
    c: np.ndarray
    force_sum_n: np.ndarray
    obj_on_floor: np.ndarray

    def assign(self, ids: np.ndarray, other: Sensed) -> None:
        """Overwrite worlds ``ids`` with ``other`` (whose rows are those worlds)."""
        for f in fields(self):
            getattr(self, f.name)[ids] = getattr(other, f.name)


class SenseTables:
    """What sensing needs of the model and config besides the worlds (built once per environment).

    obs_joints (J,): the observed SMPL-H joints. body_sel (J + 1,): MjData body of each observed joint,
    then the object. com_sel (J + 1,): the body whose subtree com their ``cvel`` refers to (the humanoid
    root, then the object). left, right: hand columns among the observed joints. sensor (4,):
    sensordata offsets of the ``lhand_obj``, ``rhand_obj``, ``human_obj`` force sensors (force at
    +1..+3) and ``obj_floor``. points_m (P, 3): the object's surface sample (template frame) [m], with
    ``tree`` (:class:`~repho_ros.sim.nearest.PointTree` arrays, compiled path) and ``query``
    (:class:`~repho_ros.sim.kinematics.SurfaceQuery`, numpy path) over it. contact_force_n: a hand is in
    contact when its hand-object net force exceeds this [N].
    """

    def __init__(self, hoi, contact_force_n: float, compiled: bool = True):
        self.obs_joints = np.array(hoi.obs_joints, np.int64)
        ids = hoi.body_ids[self.obs_joints]
        self.body_sel = np.append(ids, hoi.obj_body_id).astype(np.int64)
        self.com_sel = np.array([int(hoi.body_ids[0])] * len(ids) + [hoi.obj_body_id], np.int64)
        self.left, self.right = (np.asarray(h, np.int64) for h in hand_columns(hoi.obs_joints))
        self.sensor = np.array(
            [hoi.sensor[k].start for k in ("lhand_obj", "rhand_obj", "human_obj", "obj_floor")], np.int64
        )
        self.points_m = np.ascontiguousarray(hoi.obj.points_m, np.float64)
        self.tree = PointTree(hoi.obj.points_m).arrays if compiled else None
        self.query = None if compiled else SurfaceQuery(hoi.obj.points_m)
        self.contact_force_n = float(contact_force_n)


def sense_numpy(worlds, hoi, tables: SenseTables, ids: np.ndarray | None) -> Sensed:
    """Read worlds ``ids`` (None: all) of ``worlds`` (model ``hoi``) into a :class:`Sensed` (plain numpy,
    cKDTree)."""
    w, tab = worlds, tables
    sel = slice(None) if ids is None else ids
    st = state_from_fields(hoi, w.xpos[sel], w.xmat[sel], w.cvel[sel], w.subtree_com[sel], tab.obs_joints)
    d = tab.query.vectors(st.body_pos, st.obj_pos, st.obj_rot)
    dist = norm_last(d)
    left, right = tab.left, tab.right
    hand_dist = np.stack([dist[:, left].min(-1), dist[:, right].min(-1)], -1)
    sd = w.sensordata[sel]
    f_l, f_r, f_h = (sd[:, hoi.sensor[k]][:, 1:4] for k in ("lhand_obj", "rhand_obj", "human_obj"))
    hand_force = np.stack([norm_last(f_l), norm_last(f_r)], -1)
    force_sum = hand_force.sum(-1) + norm_last(f_h - f_l - f_r)
    floor = (sd[:, hoi.sensor["obj_floor"]][:, 0] > 0).astype(np.float64)
    return Sensed(
        st.body_pos,
        st.body_rot,
        st.body_linvel,
        st.body_angvel,
        st.obj_pos,
        st.obj_rot,
        st.obj_linvel,
        st.obj_angvel,
        d,
        hand_dist,
        hand_force,
        (hand_force > tab.contact_force_n).astype(np.float64),
        force_sum,
        floor,
    )


def sense(worlds, tables: SenseTables, ids: np.ndarray | None, into: Sensed | None = None) -> Sensed:
    """Read worlds ``ids`` (None: all) of ``worlds`` into a new :class:`Sensed` (compiled; equals
    :func:`sense_numpy` up to rounding, with the same nearest surface points), or into rows ``ids``
    of ``into`` (a Sensed of all worlds, returned)."""
    w, tab = worlds, tables
    ids = np.arange(w.n) if ids is None else np.asarray(ids, np.int64)
    n, j = ids.size, tab.body_sel.size - 1
    if into is None:
        s, out_rows = (
            Sensed(
                np.empty((n, j, 3)),
                np.empty((n, j, 3, 3)),
                np.empty((n, j, 3)),
                np.empty((n, j, 3)),
                np.empty((n, 3)),
                np.empty((n, 3, 3)),
                np.empty((n, 3)),
                np.empty((n, 3)),
                np.empty((n, j, 3)),
                np.empty((n, 2)),
                np.empty((n, 2)),
                np.empty((n, 2)),
                np.empty(n),
                np.empty(n),
            ),
            np.arange(n),
        )
    else:
        s, out_rows = into, ids
    _sense_kernel(
        w.xpos,
        w.xmat,
        w.cvel,
        w.subtree_com,
        w.sensordata,
        ids,
        out_rows,
        tab.body_sel,
        tab.com_sel,
        *tab.tree,
        tab.points_m,
        tab.left,
        tab.right,
        tab.sensor,
        tab.contact_force_n,
        s.body_pos,
        s.body_rot,
        s.body_linvel,
        s.body_angvel,
        s.obj_pos,
        s.obj_rot,
        s.obj_linvel,
        s.obj_angvel,
        s.d,
        s.hand_dist,
        s.hand_force_n,
        s.c,
        s.force_sum_n,
        s.obj_on_floor,
    )
    return s


@njit(cache=True, inline="always")
def _body(xpos, xmat, cvel, com, w, b, cb, pos, rot, lin, ang):
    """Body ``b`` of world ``w``: position pos (3,), rotation rot (3, 3), origin velocity lin (3,) and angular
    velocity ang (3,), ``cvel``'s linear part moved from the subtree com of body ``cb`` to the origin."""
    for a in range(3):
        pos[a] = xpos[w, b, a]
        ang[a] = cvel[w, b, a]
        for e in range(3):
            rot[a, e] = xmat[w, b, 3 * a + e]
    ox, oy, oz = pos[0] - com[w, cb, 0], pos[1] - com[w, cb, 1], pos[2] - com[w, cb, 2]
    lin[0] = cvel[w, b, 3] + (ang[1] * oz - ang[2] * oy)
    lin[1] = cvel[w, b, 4] + (ang[2] * ox - ang[0] * oz)
    lin[2] = cvel[w, b, 5] + (ang[0] * oy - ang[1] * ox)


@njit(cache=True)
def _sense_kernel(
    xpos,
    xmat,
    cvel,
    com,
    sensordata,
    ids,
    out_rows,
    body_sel,
    com_sel,
    pts,
    index,
    boxes,
    nodes,
    points_m,
    left,
    right,
    sensor,
    contact_force_n,
    body_pos,
    body_rot,
    body_linvel,
    body_angvel,
    obj_pos,
    obj_rot,
    obj_linvel,
    obj_angvel,
    d,
    hand_dist,
    hand_force,
    c,
    force_sum,
    floor,
):
    """Fill rows ``out_rows`` (n,) of the :class:`Sensed` arrays from MjData fields (N worlds) of worlds ``ids`` (n,).

    xpos (N, nbody, 3), xmat (N, nbody, 9), cvel (N, nbody, 6) [rot; lin at the subtree com],
    com (N, nbody, 3) subtree coms, sensordata (N, nsensordata). Body-origin linear velocity:
    ``v = v_com + w x (p - com)``.
    """
    nj = body_sel.size - 1
    stack, stack_d2 = scratch()
    tree = (pts, index, boxes, nodes, points_m)
    for i in range(ids.size):
        w, r = ids[i], out_rows[i]
        for m in range(nj):
            _body(
                xpos,
                xmat,
                cvel,
                com,
                w,
                body_sel[m],
                com_sel[m],
                body_pos[r, m],
                body_rot[r, m],
                body_linvel[r, m],
                body_angvel[r, m],
            )
        _body(xpos, xmat, cvel, com, w, body_sel[nj], com_sel[nj], obj_pos[r], obj_rot[r], obj_linvel[r], obj_angvel[r])
        for m in range(nj):
            surface_vector(tree, obj_pos[r], obj_rot[r], body_pos[r, m], d[r, m], stack, stack_d2)
        for h, cols in ((0, left), (1, right)):
            best = np.inf
            for m in cols:
                dist = np.sqrt(d[r, m, 0] * d[r, m, 0] + d[r, m, 1] * d[r, m, 1] + d[r, m, 2] * d[r, m, 2])
                best = min(best, dist)
            hand_dist[r, h] = best
        fl, fr, fh = sensor[0] + 1, sensor[1] + 1, sensor[2] + 1
        rest = 0.0
        for h, o in ((0, fl), (1, fr)):
            f0, f1, f2 = sensordata[w, o], sensordata[w, o + 1], sensordata[w, o + 2]
            hand_force[r, h] = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            c[r, h] = 1.0 if hand_force[r, h] > contact_force_n else 0.0
        for a in range(3):
            e = sensordata[w, fh + a] - sensordata[w, fl + a] - sensordata[w, fr + a]
            rest += e * e
        force_sum[r] = hand_force[r, 0] + hand_force[r, 1] + np.sqrt(rest)
        floor[r] = 1.0 if sensordata[w, sensor[3]] > 0 else 0.0
