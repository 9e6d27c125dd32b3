"""Write a side-by-side video (mp4 or gif) of an input sequence and its refinement.

:func:`render_video` runs the drawing (``frames.py``) in a worker process whose ``MUJOCO_GL`` names the
OpenGL backend, trying ``egl`` then ``osmesa`` (or only the backend ``MUJOCO_GL`` already names): the
backend must be chosen before ``mujoco`` is imported, and a process that imported it (the ``repho``
command, the metrics) cannot switch. Writing uses imageio: mp4 through the ffmpeg binary that the
``imageio-ffmpeg`` wheel ships (H.264, yuv420p, plays everywhere), gif through Pillow.

Inputs: sequence files of any supported format, or MCAP bags (the namespace given, else
``/repho/refined`` for the refined side and ``/repho/kinematic`` for the input, else the bag's first).

Errors: no working GL backend -> one :class:`~repho_ros.errors.RephoError` line naming the backends
tried and the system packages that provide them; bad input -> one line naming the file.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from repho_ros.errors import InputError, RephoError

BACKENDS = ("egl", "osmesa")
#: Worker exit code: no OpenGL context with this backend (the next one is tried).
GL_FAILED = 3
FORMATS = (".mp4", ".gif")
GL_PACKAGES = "Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa)"


def load_for_render(path: str | os.PathLike, namespace: str | None, prefer: tuple[str, ...]):
    """A sequence from a file (any supported format) or a bag (``namespace``, else the first of ``prefer``
    in the bag, else its first sequence)."""
    path = Path(path)
    if path.suffix == ".mcap":
        from msg_adapters.bagfile import bag_info, read_sequences

        found = bag_info(path)["sequences"]
        if namespace:
            if namespace not in found:
                raise InputError(path, f"no sequence namespace {namespace!r} in the bag; it has {found}")
            ns = namespace
        else:
            ns = next((p for p in prefer if p in found), found[0] if found else None)
            if ns is None:
                raise InputError(path, "no HOI sequence in this bag")
        return read_sequences(path, [ns])[ns]
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        from repho_ros.formats import load_any
    except ImportError:  # pragma: no cover - formats always ship
        from repho_ros.data.io_repho import load_sequence

        return load_sequence(path)
    return load_any(path)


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
    p.add_argument("input")
    p.add_argument("--refined")
    p.add_argument("--out", required=True)
    p.add_argument("--input-namespace")
    p.add_argument("--refined-namespace")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=352)
    p.add_argument("--max-frames", type=int, default=0)
    args = p.parse_args(argv)
    from repho_ros.render.frames import GLUnavailable, side_by_side_frames

    try:
        panels = [("input", load_for_render(args.input, args.input_namespace, ("/repho/kinematic", "/repho/refined")))]
        if args.refined:
            panels.append(
                (
                    "refined",
                    load_for_render(args.refined, args.refined_namespace, ("/repho/refined", "/repho/kinematic")),
                )
            )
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
    input_namespace: str | None = None,
    refined_namespace: str | None = None,
) -> Path:
    """Render ``input_path`` (and ``refined`` beside it) to ``out`` (.mp4 / .gif); returns ``out``.

    Raises:
        InputError: unknown output format, bad input.
        RephoError: no OpenGL backend works (names the backends tried and the packages to install).
    """
    out_path = Path(out)
    if out_path.suffix.lower() not in FORMATS:
        raise InputError(out, f"output must end in {' or '.join(FORMATS)}")
    cmd = [
        sys.executable,
        "-m",
        "repho_ros.render.video",
        str(input_path),
        "--out",
        str(out_path),
        "--width",
        str(width),
        "--height",
        str(height),
        "--max-frames",
        str(max_frames),
    ]
    if refined:
        cmd += ["--refined", str(refined)]
    if input_namespace:
        cmd += ["--input-namespace", input_namespace]
    if refined_namespace:
        cmd += ["--refined-namespace", refined_namespace]
    backends = (os.environ["MUJOCO_GL"],) if os.environ.get("MUJOCO_GL") else BACKENDS
    tried = []
    for backend in backends:
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        proc = subprocess.run(cmd, env=env, stderr=subprocess.PIPE, text=True)
        if proc.returncode == 0:
            sys.stderr.write(proc.stderr)
            return out_path
        if proc.returncode == 2:  # bad input: the worker's one line (it names the file)
            msg = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"{input_path}: bad input"
            raise RephoError(msg.split("error: ", 1)[-1])
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit code {proc.returncode}"
        tried.append(f"{backend}: {last[:160]}")
    raise RephoError(
        f"no OpenGL backend for MuJoCo's offscreen renderer (tried {'; '.join(tried)}); {GL_PACKAGES}, or set MUJOCO_GL"
    )


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
