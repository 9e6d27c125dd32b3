"""Package checks: colcon builds an ament_python package that ``ros2 run`` can resolve; the core is ROS-free."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
EXECUTABLES = ("kinematics_publisher", "tracker_node", "buffer_node", "recorder_node", "repho_graph", "repho")


def resolve_like_ros2_run(package: str, executable: str, ament_prefix_path: str) -> Path:
    """What ``ros2 run PKG EXE`` does: the first prefix with the ament index marker, then lib/PKG/EXE."""
    for prefix in ament_prefix_path.split(os.pathsep):
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / package
        if marker.is_file():
            exe = Path(prefix) / "lib" / package / executable
            if not (exe.is_file() and os.access(exe, os.X_OK)):
                raise FileNotFoundError(f"{exe} is not an executable")
            return exe
    raise LookupError(f"package {package!r} not found on AMENT_PREFIX_PATH")


@pytest.mark.ros
@pytest.mark.skipif(shutil.which("colcon", path=str(VENV_BIN)) is None, reason="colcon not installed in the venv")
def test_colcon_build_and_ros2_run_resolution(tmp_path):
    env = dict(os.environ, PATH=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    base = tmp_path / "ws"
    cmd = [
        "colcon",
        "--log-base",
        str(base / "log"),
        "build",
        "--base-paths",
        str(ROOT),
        "--packages-select",
        "repho_ros",
        "--build-base",
        str(base / "build"),
        "--install-base",
        str(base / "install"),
    ]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    log = next((base / "log").glob("build_*/logger_all.log")).read_text()
    assert "with type 'ros.ament_python' and name 'repho_ros'" in log  # package.xml parsed, not a plain python pkg
    prefix = base / "install" / "repho_ros"
    for name in EXECUTABLES:
        assert (prefix / "lib" / "repho_ros" / name).is_file(), name
    for sub in ("config/recorder_node.yaml", "config/refine.yaml", "package.xml"):
        assert (prefix / "share" / "repho_ros" / sub).is_file(), sub
    exe = resolve_like_ros2_run("repho_ros", "repho", f"/nonexistent{os.pathsep}{prefix}")
    assert exe == prefix / "lib" / "repho_ros" / "repho"
    with pytest.raises(LookupError):
        resolve_like_ros2_run("no_such_pkg", "repho", str(prefix))
    site = next((prefix / "lib").glob("python3*/site-packages"))
    run_env = dict(env, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    out = subprocess.run(
        [str(exe), "bag", "--help"], cwd=tmp_path, env=run_env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0 and "make-samples" in out.stdout, out.stderr[-2000:]


BLOCKER = textwrap.dedent("""
    import importlib.abc, pkgutil, sys
    BLOCK_PREFIXES = ("rclpy", "rcl_interfaces", "builtin_interfaces", "rosidl_runtime_py")
    class Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            top = name.split(".")[0]
            if top.startswith(BLOCK_PREFIXES) or top.endswith(("_msgs", "_srvs")):
                raise ImportError(f"blocked for this test: {name}")
            return None
    sys.meta_path.insert(0, Blocker())
    for mod in ("rclpy", "std_msgs", "geometry_msgs"):
        try:
            __import__(mod)
        except ImportError:
            pass
        else:
            raise SystemExit(f"the blocker let {mod} through")
    import repho_ros
    names = []
    for root in ("repho_ros", "msg_adapters"):
        pkg = __import__(root)
        for info in pkgutil.walk_packages(pkg.__path__, root + "."):
            if info.name == "repho_ros.nodes" or info.name.startswith("repho_ros.nodes."):
                continue
            names.append(info.name)
    for name in names:
        __import__(name)
    leaked = sorted(m for m in sys.modules if m.split(".")[0].endswith("_msgs") or m.startswith("rclpy"))
    assert not leaked, leaked
    print(len(names), "modules imported")
""")


def test_core_imports_without_ros():
    # normal interpreter start (the ROS wheels re-exec once through a .pth; never `python -S`)
    proc = subprocess.run(
        [sys.executable, "-c", BLOCKER],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    assert int(proc.stdout.split()[0]) >= 20
