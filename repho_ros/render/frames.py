"""Side-by-side frames of an input and a refined HOI sequence, drawn with MuJoCo's offscreen renderer.

Each panel is the sequence posed in the simulation model (:func:`repho_ros.sim.seq_to_qpos`: the
same bodies and object parts the policy is trained with; no simulation step, so what is shown is the
sequence itself). Colours: body grey-blue, object tan; a hand geom touching the object (a MuJoCo
contact, penetration included) red and the object orange while a hand touches it. Every panel
carries its title, ``frame t / T`` and a validity strip (green = valid, red = invalid frame, the
white mark = the current frame); an invalid current frame also says ``INVALID``.

Needs an OpenGL context: MUJOCO_GL must name a working backend before ``mujoco`` is imported
(``video.py`` takes care of that).
"""

from __future__ import annotations

import numpy as np

from repho_ros.data.sequence import HOISequence

BODY_RGBA = (0.55, 0.62, 0.75, 1.0)
OBJECT_RGBA = (0.80, 0.68, 0.48, 1.0)
CONTACT_HAND_RGBA = (0.90, 0.10, 0.10, 1.0)
CONTACT_OBJECT_RGBA = (1.00, 0.50, 0.05, 1.0)
VALID_RGB, INVALID_RGB = (40, 170, 60), (200, 40, 40)
STRIP_PX = 10


class GLUnavailable(RuntimeError):
    """No OpenGL context could be made for the offscreen renderer."""


class SequenceRenderer:
    """Renders frames of sequences that share one object (the input and its refinement).

    Args:
        seq: the sequence that sets the model (skeleton, object) and the camera.
        width, height: size of one panel [px].
    """

    def __init__(self, seq: HOISequence, width: int = 480, height: int = 352):
        import mujoco

        from repho_ros.sim import build_model_for
        from repho_ros.sim.config import SimConfig

        self.mujoco = mujoco
        self.hoi = build_model_for(seq, SimConfig(preset="body"))
        self.model = self.hoi.model
        self.width, self.height = int(width), int(height)
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, self.width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, self.height)
        self.model.vis.headlight.ambient[:] = (0.45, 0.45, 0.45)
        self.model.vis.headlight.diffuse[:] = (0.65, 0.65, 0.65)
        self.model.vis.rgba.haze[:] = (0.85, 0.88, 0.92, 1.0)
        try:
            self.renderer = mujoco.Renderer(self.model, self.height, self.width)
        except Exception as exc:  # GL errors come in backend-specific types
            raise GLUnavailable(f"{exc.__class__.__name__}: {exc}") from None
        self.data = mujoco.MjData(self.model)
        body_of_geom = self.model.geom_bodyid
        self.obj_geoms = np.flatnonzero(body_of_geom == self.hoi.obj_body_id)
        self.hand_geoms = np.concatenate([np.asarray(g, int) for g in self.hoi.hand_geom_ids])
        floor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.base_rgba = np.tile(BODY_RGBA, (self.model.ngeom, 1))
        self.base_rgba[self.obj_geoms] = OBJECT_RGBA
        if floor >= 0:
            self.base_rgba[floor] = (0.92, 0.92, 0.90, 1.0)
        root = np.asarray(seq.human.trans_m) + self.hoi.skeleton.pelvis_rest_m
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.lookat[:] = [root[:, 0].mean(), root[:, 1].mean(), 0.9]
        spread = float(np.ptp(root[:, :2], axis=0).max()) if len(root) > 1 else 0.0
        self.camera.distance = 3.0 + spread
        self.camera.azimuth, self.camera.elevation = 120.0, -18.0

    def qpos(self, seq: HOISequence) -> np.ndarray:
        """(T, nq) model states of ``seq``."""
        from repho_ros.sim import seq_to_qpos

        return seq_to_qpos(seq, self.hoi)

    def contacts(self, qpos: np.ndarray) -> tuple[np.ndarray, bool]:
        """Pose the model; returns the hand geoms touching the object and whether any does."""
        mj = self.mujoco
        self.data.qpos[:] = qpos
        self.data.qvel[:] = 0.0
        mj.mj_forward(self.model, self.data)
        touching = set()
        obj = set(self.obj_geoms.tolist())
        hands = set(self.hand_geoms.tolist())
        for c in self.data.contact[: self.data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in obj and g2 in hands:
                touching.add(g2)
            elif g2 in obj and g1 in hands:
                touching.add(g1)
        return np.array(sorted(touching), int), bool(touching)

    def panel(self, qpos: np.ndarray) -> np.ndarray:
        """(height, width, 3) uint8 image of one state, contacts coloured."""
        touching, any_touch = self.contacts(qpos)
        rgba = self.base_rgba.copy()
        rgba[touching] = CONTACT_HAND_RGBA
        if any_touch:
            rgba[self.obj_geoms] = CONTACT_OBJECT_RGBA
        self.model.geom_rgba[:] = rgba
        self.renderer.update_scene(self.data, self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def annotate(image: np.ndarray, title: str, frame: int, valid: np.ndarray) -> np.ndarray:
    """Title, ``frame t / T`` and the validity strip (bottom) drawn onto a copy of ``image``."""
    from PIL import Image, ImageDraw

    h, w = image.shape[:2]
    t_total = len(valid)
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    ok = bool(valid[frame])
    draw.rectangle([0, 0, w - 1, 34], fill=(25, 25, 30))
    draw.text((8, 4), title, fill=(255, 255, 255))
    draw.text(
        (8, 19),
        f"frame {frame + 1} / {t_total}" + ("" if ok else "  INVALID"),
        fill=(255, 255, 255) if ok else (255, 90, 90),
    )
    y0 = h - STRIP_PX
    for t in range(t_total):
        x0, x1 = int(t * w / t_total), int((t + 1) * w / t_total)
        draw.rectangle([x0, y0, max(x0, x1 - 1), h - 1], fill=VALID_RGB if valid[t] else INVALID_RGB)
    xc = int((frame + 0.5) * w / t_total)
    draw.rectangle([max(0, xc - 1), y0 - 4, min(w - 1, xc + 1), h - 1], fill=(255, 255, 255))
    return np.asarray(img)


def side_by_side_frames(
    panels: list[tuple[str, HOISequence]], width: int = 480, height: int = 352, max_frames: int = 0, progress=None
):
    """Yield (height, width * len(panels), 3) uint8 frames of the sequences side by side.

    Args:
        panels: ``[(title, sequence)]``, all with the same frame count and object (the first sets the
            model and the camera).
        max_frames: render only the first that many frames (0 = all).
        progress: optional ``fn(done, total)``.
    """
    t_total = panels[0][1].num_frames
    for title, seq in panels[1:]:
        if seq.num_frames != t_total:
            raise ValueError(f"{title} has {seq.num_frames} frames, {panels[0][0]} {t_total}")
    renderer = SequenceRenderer(panels[0][1], width, height)
    try:
        states = [renderer.qpos(seq) for _, seq in panels]
        n = t_total if max_frames <= 0 else min(t_total, int(max_frames))
        for t in range(n):
            images = [
                annotate(renderer.panel(q[t]), title, t, np.asarray(seq.valid, bool))
                for (title, seq), q in zip(panels, states)
            ]
            if progress is not None:
                progress(t + 1, n)
            yield np.concatenate(images, axis=1)
    finally:
        renderer.close()
