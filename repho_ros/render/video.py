"""Write a side-by-side video (mp4 or gif) of an input sequence and its refinement.

:func:`render_video` runs the drawing (``frames.py``) in a worker process whose ``MUJOCO_GL`` names the
OpenGL backend, trying ``egl`` then ``osmesa`` (or only the backend ``MUJOCO_GL`` already names): the
backend must be chosen before ``mujoco`` is imported, and a process that imported it (the ``repho``
command, the metrics) cannot switch. Writing uses imageio: mp4 through the ffmpeg binary that the
``imageio-ffmpeg`` wheel ships (H.264, yuv420p, plays everywhere), gif through Pillow.

Inputs: whatever ``repho refine`` reads (:func:`repho_ros.cli.inputs.load_input`, with the same input
options; a bag's namespace given, else ``/repho/kinematic`` for the input and ``/repho/refined`` for the
refined side, else the other, else the bag's only one). :func:`load_panels` reads them here, before the
worker starts: a camera-frame input (VisTracker, BEHAVE, InterCap) is put into the world frame the refined
file records (its ``world_from_source``), so both panels share one world; the worker gets them as project
files.

Errors: no working GL backend -> one :class:`~repho_ros.errors.RephoError` line naming the backends
tried and the system packages that provide them; bad input -> one line naming the file.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from repho_ros.errors import InputError, RephoError

BACKENDS = ("egl", "osmesa")
#: Worker exit code: no OpenGL context with this backend (the next one is tried).
GL_FAILED = 3
FORMATS = (".mp4", ".gif")
GL_PACKAGES = "Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa)"


def load_panels(input_path, refined=None, inputs=None, refined_namespace: str | None = None) -> list:
    """``[("input", seq), ("refined", seq)]`` (the second only with ``refined``), read with the input options
    ``inputs`` (:class:`repho_ros.cli.inputs.InputOptions`; default: none given).

    A camera-frame input is put into the world the refined sequence records (its ``world_from_source``, when
    that is not the identity), so both are drawn in one frame; given ``--up/--floor/--extrinsics`` are then
    ignored with a warning. Otherwise the input's world frame is estimated or overridden as ``repho refine``
    does."""
    from repho_ros.cli.inputs import KINEMATIC, REFINED, InputOptions, is_bag
    from repho_ros.formats import detect_format
    from repho_ros.formats.checks import warn

    inputs = inputs or InputOptions(namespace=None)
    camera_frame = not is_bag(input_path) and detect_format(input_path) != "repho"  # raises for a missing input
    if not refined:
        return [("input", inputs.load(input_path, prefer=(KINEMATIC, REFINED)))]
    ref = inputs.load(refined, refined_namespace, prefer=(REFINED, KINEMATIC))
    frame = None
    if camera_frame and not np.allclose(ref.world_from_source, np.eye(4)):
        frame = np.asarray(ref.world_from_source, float)
        if inputs.world is not None and not inputs.world.empty:
            warn(
                input_path,
                "world_frame",
                f"drawn in the world frame {refined} records; {inputs.world.describe()} ignored",
            )
    seq = inputs.load(input_path, prefer=(KINEMATIC, REFINED), world_from_source=frame)
    return [("input", seq), ("refined", ref)]


def write_video(frames, path: str | os.PathLike, fps: float) -> int:
    """Write an iterable of (H, W, 3) uint8 frames to ``path`` (.mp4 or .gif); returns the frame count."""
    import imageio.v2 as imageio

    from repho_ros.fileio import atomic_write

    path = Path(path)
    n = 0

    def write(tmp: Path) -> None:
        nonlocal n
        if path.suffix == ".mp4":
            writer = imageio.get_writer(
                tmp,
                format="FFMPEG",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                quality=7,
                macro_block_size=16,
                ffmpeg_log_level="error",
            )
        else:
            writer = imageio.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
        try:
            for frame in frames:
                writer.append_data(frame)
                n += 1
        finally:
            writer.close()
        if n == 0:
            raise InputError(path, "no frames to write")

    atomic_write(path, write)
    return n


def _worker(argv: list[str]) -> int:
    """The drawing process (``python -m repho_ros.render.video ...``); exit 3 = no GL context."""
    p = argparse.ArgumentParser()
    p.add_argument("input", help="project file")
    p.add_argument("--refined", help="project file")
    p.add_argument("--out", required=True)
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=352)
    p.add_argument("--max-frames", type=int, default=0)
    args = p.parse_args(argv)
    from repho_ros.data.io_repho import load_sequence
    from repho_ros.render.frames import GLUnavailable, side_by_side_frames

    try:
        panels = [("input", load_sequence(args.input))]
        if args.refined:
            panels.append(("refined", load_sequence(args.refined)))
        start = time.monotonic()

        def progress(done: int, total: int) -> None:
            if done == total or done % 30 == 0:
                rate = done / max(time.monotonic() - start, 1e-9)
                print(
                    f"[repho render] {done}/{total} frames, ETA {(total - done) / max(rate, 1e-9):.0f} s",
                    file=sys.stderr,
                    flush=True,
                )

        fps = float(panels[0][1].fps)
        n = write_video(side_by_side_frames(panels, args.width, args.height, args.max_frames, progress), args.out, fps)
    except GLUnavailable as exc:
        print(str(exc), file=sys.stderr, flush=True)
        return GL_FAILED
    except RephoError as exc:
        print(f"repho render: error: {exc}", file=sys.stderr, flush=True)
        return 2
    print(f"[repho render] wrote {args.out}: {n} frames at {fps:g} fps", file=sys.stderr, flush=True)
    return 0


def render_video(
    input_path: str,
    out: str,
    refined: str | None = None,
    width: int = 480,
    height: int = 352,
    max_frames: int = 0,
    inputs=None,
    refined_namespace: str | None = None,
) -> Path:
    """Render ``input_path`` (and ``refined`` beside it) to ``out`` (.mp4 / .gif); returns ``out``.

    ``inputs``: the input options (:class:`repho_ros.cli.inputs.InputOptions`) both are read with
    (:func:`load_panels`); ``refined_namespace``: the namespace of a bag ``refined``.

    Raises:
        InputError: unknown output format, bad input.
        RephoError: no OpenGL backend works (names the backends tried and the packages to install).
    """
    out_path = Path(out)
    if out_path.suffix.lower() not in FORMATS:
        raise InputError(out, f"output must end in {' or '.join(FORMATS)}")
    from repho_ros.data.io_repho import save_sequence

    panels = load_panels(input_path, refined, inputs, refined_namespace)
    with tempfile.TemporaryDirectory(prefix="repho_render_") as tmp:
        files = [str(save_sequence(seq, Path(tmp) / f"{title}.npz")) for title, seq in panels]
        _run_worker(files, out_path, width, height, max_frames)
    return out_path


def _run_worker(files: list[str], out_path: Path, width: int, height: int, max_frames: int) -> None:
    """Draw the project ``files`` (input, refined) in the worker, trying the GL backends in turn."""
    cmd = [
        sys.executable,
        "-m",
        "repho_ros.render.video",
        files[0],
        "--out",
        str(out_path),
        "--width",
        str(width),
        "--height",
        str(height),
        "--max-frames",
        str(max_frames),
    ]
    if len(files) > 1:
        cmd += ["--refined", files[1]]
    backends = (os.environ["MUJOCO_GL"],) if os.environ.get("MUJOCO_GL") else BACKENDS
    tried = []
    for backend in backends:
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        proc = subprocess.run(cmd, env=env, stderr=subprocess.PIPE, text=True)
        if proc.returncode == 0:
            sys.stderr.write(proc.stderr)
            return
        if proc.returncode == 2:  # bad input: the worker's one line (it names the file)
            msg = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"{files[0]}: bad input"
            raise RephoError(msg.split("error: ", 1)[-1])
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit code {proc.returncode}"
        tried.append(f"{backend}: {last[:160]}")
    raise RephoError(
        f"no OpenGL backend for MuJoCo's offscreen renderer (tried {'; '.join(tried)}); {GL_PACKAGES}, or set MUJOCO_GL"
    )


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
