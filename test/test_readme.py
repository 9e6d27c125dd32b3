"""The README's command blocks run as written, on files in the real layouts.

Every line of a ```bash block of README.md that starts with ``.venv/bin/repho`` is read from the README as
it stands and run in-process (``repho_ros.cli.main.main``), in order, in a temporary folder where
:func:`write_readme_files` put the files the README names, in their real layouts: the VisTracker pickle
``recon_Date03/Date03_Sub04_boxlong_k1.pkl`` (template in ``objects/``), the BEHAVE root
``BEHAVE/sequences/Date03_Sub04_boxlong/`` + ``BEHAVE/objects/``, the project file ``gt_boxlong.npz`` and a
crashed recording ``out/demo/refined.mcap.part``. So the README's relative paths are the fixture files; a
README path without a fixture file fails the test.

Flags appended (and nothing else changed): ``repho refine`` and ``repho batch`` get ``--preset test``
(128 samples) when the README's command names no ``--preset``, ``--minutes`` or ``--samples``: the
README's default budget is the 20-minute ``cpu`` preset.
"""

from __future__ import annotations

import ctypes.util
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from repho_ros.cli.main import main
from repho_ros.data.io_repho import load_sequence, save_sequence
from test.fixtures import standing_box_sequence

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ".venv/bin/repho"
FRAMES = 24
SEQ = "Date03_Sub04_boxlong"
#: A camera 3 m in front of the scene, looking along world +Y (the real formats are in camera frames).
CAMERA_FROM_WORLD = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 3.0], [0, 0, 0, 1]])
BUDGET_FLAGS = ("--preset", "--minutes", "--samples")
TINY_BUDGET = ["--preset", "test"]


def readme_blocks(text: str) -> list[list[tuple[int, str]]]:
    """The ``repho`` lines ``(line number, text)`` of each ```bash block that has any."""
    blocks: list[list[tuple[int, str]]] = []
    current = None  # the lines of the open fence (None: outside one)
    bash = False
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if stripped.startswith("```"):
            if current is None:
                current, bash = [], stripped == "```bash"
            else:
                if bash and current:
                    blocks.append(current)
                current = None
        elif current is not None and bash and stripped.startswith(PROGRAM + " "):
            current.append((number, stripped))
    return blocks


def readme_block(subcommand: str) -> list[tuple[int, str]]:
    """The README block whose first command is ``repho <subcommand>``."""
    blocks = readme_blocks((ROOT / "README.md").read_text())
    found = [b for b in blocks if shlex.split(b[0][1], comments=True)[1] == subcommand]
    assert len(found) == 1, f"README.md has {len(found)} ```bash blocks starting with 'repho {subcommand}'"
    return found[0]


def argv_of(line: str) -> list[str]:
    """The arguments of a README command (program and comment removed, the tiny budget appended)."""
    words = shlex.split(line, comments=True)
    assert words[0] == PROGRAM
    argv = words[1:]
    if argv[0] in ("refine", "batch") and not any(w.split("=")[0] in BUDGET_FLAGS for w in argv):
        argv += TINY_BUDGET
    return argv


def option(argv: list[str], name: str) -> str | None:
    return argv[argv.index(name) + 1] if name in argv else None


def write_readme_files(root: Path) -> None:
    """The files the README's commands read, in the VisTracker, BEHAVE, project and MCAP layouts."""
    from repho_ros.formats import write_behave, write_vistracker
    from test.test_faults_bag import crashed_recording

    seq = standing_box_sequence(FRAMES)
    seq.name, seq.obj.name = SEQ, "boxlong"
    write_vistracker(seq, root, CAMERA_FROM_WORLD, save_name="Date03")  # recon_Date03/<seq>_k1.pkl, objects/
    write_behave(seq, root / "BEHAVE" / "sequences", CAMERA_FROM_WORLD)
    shutil.move(root / "BEHAVE" / "sequences" / "objects", root / "BEHAVE" / "objects")
    save_sequence(seq, root / "gt_boxlong.npz")
    (root / "out" / "demo").mkdir(parents=True)
    crashed_recording(root / "out" / "demo" / "refined.mcap.part", frames_flushed=20)


def have_gl() -> bool:
    return any(ctypes.util.find_library(name) for name in ("EGL", "OSMesa"))


def subcommand(line: str) -> str:
    return shlex.split(line, comments=True)[1]


def check_output(argv: list[str]) -> None:
    """What a README command wrote, in numbers the fixture fixes (24 frames, 480 x 352 panels)."""
    import imageio_ffmpeg

    from msg_adapters.bagfile import bag_info

    out = option(argv, "--out")
    if argv[0] == "refine" or argv[:2] == ["bag", "export"]:
        assert load_sequence(out).num_frames == FRAMES
    elif argv[0] == "render":  # every frame; input and refined side by side (imageio_ffmpeg: a plain decoder)
        frames = imageio_ffmpeg.read_frames(out)
        size = next(frames)["size"]
        assert size == ((2 if "--refined" in argv else 1) * 480, 352) and sum(1 for _ in frames) == FRAMES
    elif argv[0] == "batch":
        assert load_sequence(Path(out) / SEQ / "refined.npz").num_frames == FRAMES
        assert SEQ in (Path(out) / "summary.md").read_text()
    elif argv[:2] == ["bag", "import"]:
        want = {"/repho/kinematic"} | ({"/repho/ground_truth"} if "--gt" in argv else set())
        assert want <= set(bag_info(out)["sequences"])
    elif argv[:2] == ["bag", "recover"]:
        assert bag_info(out or argv[2][: -len(".part")])["complete"]


def run_block(block: list[tuple[int, str]], capfd) -> list[list[str]]:
    """Run the block's commands in order and check what each wrote; fail naming the README line of the first
    that fails."""
    ran = []
    for number, line in block:
        argv = argv_of(line)
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse refused the command line
            code = exc.code
        out, err = capfd.readouterr()
        if argv[0] == "render" and not have_gl():  # the README's promise without an OpenGL library
            assert code == 2 and "no OpenGL backend" in err, f"README.md:{number}: {line}\n{err[-2000:]}"
            continue
        assert code == 0, f"README.md:{number}: {line} -> exit code {code}\n{err[-2000:]}"
        out_path = option(argv, "--out")
        assert out_path is None or Path(out_path).exists(), f"README.md:{number}: {line} wrote no {out_path}"
        check_output(argv)
        ran.append(argv)
    return ran


def test_readme_block_parser_reads_commands_and_budget():
    text = (
        "a\n```bash\n.venv/bin/repho refine x.pkl --out y.npz   # note\nmake demo\n```\n"
        "```python\n.venv/bin/repho x\n```\n"
    )
    assert readme_blocks(text) == [[(3, ".venv/bin/repho refine x.pkl --out y.npz   # note")]]
    assert argv_of(readme_blocks(text)[0][0][1]) == ["refine", "x.pkl", "--out", "y.npz", "--preset", "test"]
    assert argv_of(".venv/bin/repho refine x --out y --minutes 2") == ["refine", "x", "--out", "y", "--minutes", "2"]


def test_readme_refine_your_own_file_runs_as_written(tmp_path, monkeypatch, capfd):
    """The block's commands but ``repho batch`` (the next test: Ray makes it slow), in order."""
    write_readme_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    ran = run_block([c for c in readme_block("refine") if subcommand(c[1]) != "batch"], capfd)
    assert [a[0] for a in ran].count("refine") >= 2 and {"eval", "render"} <= {a[0] for a in ran}


@pytest.mark.slow
def test_readme_batch_command_runs_as_written(tmp_path, monkeypatch, capfd):
    write_readme_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    ran = run_block([c for c in readme_block("refine") if subcommand(c[1]) == "batch"], capfd)
    assert len(ran) >= 1


def test_readme_synth_and_bag_commands_run_as_written(tmp_path, monkeypatch, capfd):
    write_readme_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    ran = run_block(readme_block("synth"), capfd)
    assert {a[0] for a in ran} == {"synth", "bag"}
    assert {a[1] for a in ran if a[0] == "bag"} == {"import", "info", "export", "recover", "make-samples"}


@pytest.mark.parametrize("extra", ["", "--no-such-option"])
def test_a_failing_readme_command_fails_naming_its_line(tmp_path, monkeypatch, capfd, extra):
    monkeypatch.chdir(tmp_path)  # no files: the input is missing (exit 2), or argparse refuses the option (exit 2)
    block = [(7, f"{PROGRAM} eval --gt missing.npz --pred missing.npz {extra}")]
    with pytest.raises(AssertionError, match="README.md:7: .* -> exit code 2"):
        run_block(block, capfd)
