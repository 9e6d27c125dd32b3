"""Per-frame metric terms of one reconstruction against its ground truth.

Computed once per (GT, reconstruction) pair on the *alignable* frames (GT valid and reconstruction
valid); :mod:`repho_ros.metrics.totals` then reduces them over any frame mask (own successful frames,
or the intersection with another method's), so every metric can be restricted without recomputing.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError
from repho_ros.metrics.alignment import PointStats, similarity_from_stats, window_bounds
from repho_ros.metrics.chamfer import chamfer_cm, posed_chamfer_cm, query_subset
from repho_ros.metrics.config import MetricsConfig
from repho_ros.metrics.contact import contact_frames
from repho_ros.metrics.geometry import body_points, object_lowest_z, object_model, object_points_world
from repho_ros.metrics.interaction import interaction_frames, kept_frames
from repho_ros.metrics.success import object_jerk


@dataclass
class FrameMetrics:
    """Per-frame terms of T frames (NaN / False where undefined).

    Attributes:
        fps: frame rate [Hz].
        alignable: (T,) GT valid and reconstruction valid: the frames every 3D term is computed on.
        pred_valid: (T,) the reconstruction's success mask (SR-B / SR-F).
        cd_h_cm, cd_o_cm: (T,) windowed-aligned Chamfer distances [cm].
        hand_contact_gt, hand_contact_pred: (T,) a hand touches the object (GT / reconstruction).
        contdist_h_cm, contdist_w_cm: (T,) contact distances [cm]; NaN where GT has no contact point.
        pen_cm: (T,) penetration depth of the reconstruction [cm].
        obj_air_gt: (T,) the GT object is off the ground.
        obj_unsupported: (T,) the reconstructed object touches neither ground nor human.
        interacting: (T,) the GT object, or the reconstruction's, is held up or moving (``metrics/interaction.py``).
        interaction_kept: (T,) the reconstruction's object keeps the GT's support state and is near it.
        jerk: (T - 3,) mean object vertex jerk of frames t..t+3 [m/s^3].
    """

    fps: float
    alignable: np.ndarray
    pred_valid: np.ndarray
    cd_h_cm: np.ndarray
    cd_o_cm: np.ndarray
    hand_contact_gt: np.ndarray
    hand_contact_pred: np.ndarray
    contdist_h_cm: np.ndarray
    contdist_w_cm: np.ndarray
    pen_cm: np.ndarray
    obj_air_gt: np.ndarray
    obj_unsupported: np.ndarray
    interacting: np.ndarray
    interaction_kept: np.ndarray
    jerk: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.alignable.shape[0])


def check_pair(gt: HOISequence, pred: HOISequence, gt_source: str = "gt", pred_source: str = "pred") -> None:
    """Raise InputError unless the two sequences can be compared frame by frame."""
    if gt.num_frames != pred.num_frames:
        raise InputError(
            pred_source,
            f"has {pred.num_frames} frames but the ground truth {gt_source} has {gt.num_frames}",
            "frame_times_s",
        )
    if abs(float(gt.fps) - float(pred.fps)) > 1e-6 * max(float(gt.fps), 1.0):
        raise InputError(pred_source, f"fps {pred.fps} differs from the ground truth's {gt.fps}", "fps")


def compute_frame_metrics(
    gt: HOISequence,
    pred: HOISequence,
    cfg: MetricsConfig | None = None,
    gt_source: str = "gt",
    pred_source: str = "pred",
) -> FrameMetrics:
    """All per-frame terms of ``pred`` against ``gt`` (see the package docstring for definitions)."""
    cfg = cfg or MetricsConfig()
    check_pair(gt, pred, gt_source, pred_source)
    body = body_points(cfg)
    m_gt = object_model(gt.obj.mesh, cfg, f"{gt_source} (object {gt.obj.name})")
    m_pred = object_model(pred.obj.mesh, cfg, f"{pred_source} (object {pred.obj.name})")
    shared = m_gt.key == m_pred.key
    t_total = gt.num_frames
    alignable = np.asarray(gt.valid, bool) & np.asarray(pred.valid, bool)
    nan = np.full(t_total, np.nan)
    out = FrameMetrics(
        fps=float(gt.fps),
        alignable=alignable,
        pred_valid=np.asarray(pred.valid, bool).copy(),
        cd_h_cm=nan.copy(),
        cd_o_cm=nan.copy(),
        hand_contact_gt=np.zeros(t_total, bool),
        hand_contact_pred=np.zeros(t_total, bool),
        contdist_h_cm=nan.copy(),
        contdist_w_cm=nan.copy(),
        pen_cm=np.zeros(t_total),
        obj_air_gt=np.zeros(t_total, bool),
        obj_unsupported=np.zeros(t_total, bool),
        interacting=np.zeros(t_total, bool),
        interaction_kept=np.zeros(t_total, bool),
        jerk=object_jerk(pred.obj.rot, pred.obj.trans_m, pred.obj.scale, m_pred.jerk_vertices, pred.fps),
    )
    chunk = max(int(cfg.chunk_frames), 1)
    stats, touch = [], np.zeros(t_total, bool)
    for c0 in range(0, t_total, chunk):
        fr = slice(c0, min(c0 + chunk, t_total))
        bg, bp = body.pose(gt, fr), body.pose(pred, fr)
        cf = contact_frames(gt, pred, fr, bg, bp, body.is_hand, m_gt, m_pred, cfg)
        out.hand_contact_gt[fr], out.hand_contact_pred[fr] = cf.hand_contact_gt, cf.hand_contact_pred
        out.contdist_h_cm[fr], out.contdist_w_cm[fr] = cf.contdist_h_cm, cf.contdist_w_cm
        out.pen_cm[fr], touch[fr] = cf.pen_cm, cf.human_touch_pred
        st = PointStats.of(bp, bg)
        if shared:
            st = st + PointStats.of(object_points_world(m_pred, pred, fr), object_points_world(m_gt, gt, fr))
        stats.append(st)
    ground = float(cfg.ground_contact_m)
    low_gt, low_pred = object_lowest_z(m_gt, gt), object_lowest_z(m_pred, pred)
    out.obj_air_gt[:] = low_gt > ground
    out.obj_unsupported[:] = (low_pred > ground) & ~touch
    out.interacting[:] = interaction_frames(low_gt, gt.obj.trans_m, gt.fps, cfg) | interaction_frames(
        low_pred, pred.obj.trans_m, pred.fps, cfg
    )
    out.interaction_kept[:] = kept_frames(low_gt, low_pred, gt.obj.trans_m, pred.obj.trans_m, cfg)
    start, stop = window_bounds(alignable, cfg.window_frames)
    scale, rot, trans = similarity_from_stats(PointStats.concat(stats).window_sums(start, stop))
    _chamfer_pass(gt, pred, body, m_gt, m_pred, (scale, rot, trans), alignable, out, cfg)
    for name in ("contdist_h_cm", "contdist_w_cm"):
        getattr(out, name)[~alignable] = np.nan
    out.pen_cm[~alignable] = 0.0
    return out


def _chamfer_pass(gt, pred, body, m_gt, m_pred, align, alignable, out: FrameMetrics, cfg: MetricsConfig) -> None:
    """Fill cd_h_cm / cd_o_cm for the alignable frames (threads over frames)."""
    scale, rot, trans = align
    frames = np.flatnonzero(alignable)
    chunk = max(int(cfg.chunk_frames), 1)
    qb = query_subset(body.num_points, cfg.chamfer_queries)
    qg, qp = (query_subset(len(m.points), cfg.chamfer_queries) for m in (m_gt, m_pred))

    def one(args):
        t, bg, bp = args
        s, r, tr = scale[t], rot[t], trans[t]
        cd_h = chamfer_cm(bg, s * bp @ r.T + tr, qb, qb)
        pose_g = (gt.obj.scale, gt.obj.rot[t], gt.obj.trans_m[t])
        pose_p = (s * pred.obj.scale, r @ pred.obj.rot[t], s * r @ pred.obj.trans_m[t] + tr)
        cd_o = posed_chamfer_cm(m_gt.points, m_gt.tree, pose_g, m_pred.points, m_pred.tree, pose_p, qg, qp)
        return t, cd_h, cd_o

    with ThreadPoolExecutor(max(int(cfg.num_threads), 1)) as pool:
        for c0 in range(0, len(frames), chunk):
            sel = frames[c0 : c0 + chunk]
            fr = slice(int(sel[0]), int(sel[-1]) + 1)
            bg, bp = body.pose(gt, fr), body.pose(pred, fr)
            jobs = [(int(t), bg[t - fr.start], bp[t - fr.start]) for t in sel]
            for t, cd_h, cd_o in pool.map(one, jobs):
                out.cd_h_cm[t], out.cd_o_cm[t] = cd_h, cd_o
