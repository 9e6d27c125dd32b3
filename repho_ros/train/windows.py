"""Windowed refinement of long sequences: where the windows lie and where one hands over to the next.

A long recording (tens of seconds, several interactions) is split into overlapping windows of about
``window_s``; each window's policy is trained as its own task (a :class:`~repho_ros.train.refiner.Refiner`
on ``seq.slice(start, stop)``), and ``window_stitch.py`` rolls them out as one motion: window k's policy
runs up to its switch frame, where the exact simulated state passes to window k + 1's policy.

Switch frames: the ``K - 1`` switches start evenly spaced (``T / K`` frames apart, ``K`` windows); each moves
to the most stable frame within ``search_s`` of its place, the one with the lowest input speed
(:func:`stability_score`: mean body-joint speed + object speed + object radius x angular speed [m/s],
averaged over ``smooth_s``): a person standing, the object at rest or held still. A state handed over there
is one the next policy can pick up from (little momentum, no contact being made or broken). Window k spans
``[switch_{k-1} - h, switch_k + h]`` with ``h`` half the overlap, so the next policy's training starts
(drawn over all of its window's frames) include the frames around its switch. Window lengths are therefore
between ``T / K - 2 search + overlap`` and ``T / K + 2 search + overlap`` [s] (with ``T / K <= window_s -
overlap_s``): memory and samples per window do not grow with the sequence.

Defaults: 8 s windows with 1.5 s of overlap and a 1.5 s search. 8 s is the length of the short clips the
presets are tuned for (3-10 s; one or two interactions), so a window at the preset's budget is a clip of the
kind the preset refines; 1.5 s of overlap (0.75 s, 22 frames at 30 fps, each side of the switch) is longer
than the goal horizon (16 control steps) and the invalid tail of a failure (``invalid_tail_steps``), and the
search reaches the pauses between interactions, which come every few seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from repho_ros.config import doc_field
from repho_ros.data.sequence import HOISequence
from repho_ros.errors import InputError


@dataclass
class WindowConfig:
    """How long sequences are refined window by window (``refine.windows`` of a preset in config/refine.yaml)."""

    auto_above_s: float = doc_field(
        12.0, "sequences longer than this are refined in windows by repho refine / batch [s]; 0 = never"
    )
    window_s: float = doc_field(8.0, "longest stretch between two switches plus the overlap [s]")
    overlap_s: float = doc_field(1.5, "frames two neighbouring windows share around their switch frame [s]")
    search_s: float = doc_field(1.5, "a switch moves to the most stable frame within this of its even place [s]")
    smooth_s: float = doc_field(0.3, "the stability score is averaged over this span [s]")
    cpus_per_window: int = doc_field(1, "CPUs each window's task reserves (Ray num_cpus) and threads it uses")
    workers: int = doc_field(0, "windows trained at once; 0 = CPUs of this machine or cluster // cpus_per_window")

    def check(self, source: str = "windows") -> None:
        """InputError (one line) unless the lengths make sense together."""
        if not self.window_s > 0 or not 0 < self.overlap_s < self.window_s:
            raise InputError(source, f"need 0 < overlap_s ({self.overlap_s}) < window_s ({self.window_s})", "window_s")
        if self.search_s < 0 or self.smooth_s < 0 or self.cpus_per_window < 1 or self.workers < 0:
            raise InputError(source, "search_s, smooth_s, workers must be >= 0 and cpus_per_window >= 1", "windows")


@dataclass(frozen=True)
class WindowPlan:
    """The windows of one sequence of ``num_frames`` frames.

    Attributes:
        starts, stops: (K,) first frame and one past the last frame of each window.
        switches: (K - 1,) the frame where window k hands its simulated state to window k + 1
            (inside both windows, ``starts[k + 1] < switches[k] < stops[k] - 1``).
    """

    starts: np.ndarray
    stops: np.ndarray
    switches: np.ndarray
    num_frames: int

    @property
    def count(self) -> int:
        return len(self.starts)

    def owner(self, frame: int) -> int:
        """The window whose policy drives ``frame``: window k from ``switches[k - 1]`` up to ``switches[k]``."""
        return int(np.searchsorted(self.switches, frame, side="right"))

    def end_of(self, k: int) -> int:
        """The last frame window k's policy drives: its switch, or the sequence's last frame."""
        return int(self.switches[k]) if k < len(self.switches) else self.num_frames - 1

    def lengths_s(self, fps: float) -> np.ndarray:
        return (self.stops - self.starts) / fps

    def to_dict(self) -> dict:
        return {
            "starts": self.starts.tolist(),
            "stops": self.stops.tolist(),
            "switches": self.switches.tolist(),
            "num_frames": int(self.num_frames),
        }


def stability_score(seq: HOISequence, smooth_s: float) -> np.ndarray:
    """(T,) input speed [m/s] per frame: mean speed of the 52 body joints + object speed + object radius x its
    angular speed, averaged over ``smooth_s``; frames next to an invalid input frame score infinity."""
    from repho_ros.body.skeleton import Skeleton

    fps, t = seq.fps, seq.num_frames
    joints = Skeleton.mean_shape().forward_kinematics(seq.human.pose_aa, seq.human.trans_m)[0]  # (T, 52, 3)
    body = np.linalg.norm(np.diff(joints, axis=0), axis=-1).mean(axis=1) * fps
    obj = np.linalg.norm(np.diff(seq.obj.trans_m, axis=0), axis=-1) * fps
    rel = np.einsum("tji,tjk->tik", seq.obj.rot[:-1], seq.obj.rot[1:])
    angle = np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)) * fps
    radius = 0.5 * float(np.linalg.norm(np.ptp(np.asarray(seq.obj.mesh.vertices), axis=0))) * seq.obj.scale
    step = body + obj + radius * angle  # (T - 1,): speed between frames t and t + 1
    speed = np.concatenate([[step[0]], 0.5 * (step[:-1] + step[1:]), [step[-1]]]) if t > 2 else np.zeros(t)
    k = max(1, int(round(smooth_s * fps)) | 1)
    smooth = np.convolve(np.pad(speed, k // 2, mode="edge"), np.ones(k) / k, mode="valid")
    bad = ~np.asarray(seq.valid, bool)
    bad = bad | np.roll(bad, 1) | np.roll(bad, -1)
    return np.where(bad, np.inf, smooth)


def plan_windows(seq: HOISequence, cfg: WindowConfig, window_s: float | None = None) -> WindowPlan:
    """The windows of ``seq`` (see the module docstring); ``window_s`` overrides ``cfg.window_s``."""
    cfg.check()
    fps, t = seq.fps, seq.num_frames
    length_s = window_s or cfg.window_s
    if not cfg.overlap_s < length_s:
        raise InputError("--window-s", f"a window ({length_s} s) must be longer than the overlap ({cfg.overlap_s} s)")
    half = max(1, int(round(0.5 * cfg.overlap_s * fps)))
    count = max(1, int(np.ceil((t / fps - cfg.overlap_s) / (length_s - cfg.overlap_s))))
    if count == 1 or t < 6 * half:
        return WindowPlan(np.array([0]), np.array([t]), np.zeros(0, np.int64), t)
    score = stability_score(seq, cfg.smooth_s)
    search = int(round(cfg.search_s * fps))
    switches: list[int] = []
    for k in range(1, count):
        nominal = int(round(k * t / count))
        lo = max(nominal - search, (switches[-1] if switches else 0) + 2 * half + 1, half + 1)
        hi = min(nominal + search, t - 2 * half - 2)
        if hi < lo:
            lo = hi = int(np.clip(nominal, half + 1, t - 2 * half - 2))
        cand = np.arange(lo, hi + 1)
        switches.append(int(cand[np.argmin(score[cand])]))
    sw = np.array(switches, np.int64)
    starts = np.concatenate([[0], sw - half])
    stops = np.concatenate([sw + half + 1, [t]])
    return WindowPlan(starts.astype(np.int64), stops.astype(np.int64), sw, t)


def use_windows(seq: HOISequence, cfg: WindowConfig, window_s: float | None, no_windows: bool) -> bool:
    """Whether ``repho refine`` / ``repho batch`` refine ``seq`` in windows: never with ``no_windows``, always with
    a ``window_s`` (``--window-s``), else when it is longer than ``cfg.auto_above_s`` (0: never)."""
    if no_windows:
        return False
    if window_s:
        return True
    return cfg.auto_above_s > 0 and seq.num_frames / seq.fps > cfg.auto_above_s
