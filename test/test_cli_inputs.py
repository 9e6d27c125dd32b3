"""The input options shared by the subcommands that read a sequence, and the loader behind them."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from repho_ros.body.skeleton import Skeleton
from repho_ros.cli.main import main
from repho_ros.data.io_repho import save_sequence
from test.fixtures import STAND_PELVIS_Z, standing_box_sequence

#: A camera 3 m in front of the scene at floor height, looking along world +Y (OpenCV axes).
CAMERA_FROM_WORLD = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 3.0], [0, 0, 0, 1]])
INPUT_OPTIONS = ("--object-dir", "--namespace", "--up", "--floor", "--extrinsics")
READERS = (["refine"], ["eval"], ["render"], ["batch"], ["bag", "import"])


def behave_root(root, name="Date03_Sub04_boxlong", frames=12):
    """``root/sequences/<name>/`` + ``root/objects/boxlong/`` (BEHAVE's layout); returns the sequence folder."""
    from repho_ros.formats import write_behave

    seq = standing_box_sequence(frames)
    seq.name, seq.obj.name = name, "boxlong"
    folder = write_behave(seq, root / "sequences", CAMERA_FROM_WORLD)
    shutil.move(root / "sequences" / "objects", root / "objects")
    return folder


def help_groups(argv: list[str], capsys) -> dict[str, str]:
    """``{group title: its lines}`` of ``repho <argv> --help``."""
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    groups, title = {}, None
    for line in capsys.readouterr().out.splitlines():
        if line and not line.startswith(" ") and line.endswith(":"):
            title = line[:-1]
            groups[title] = ""
        elif title is not None:
            groups[title] += line + "\n"
    return groups


@pytest.mark.parametrize("argv", READERS, ids=" ".join)
def test_every_reading_subcommand_shows_the_input_options_in_one_group(argv, capsys):
    groups = help_groups(argv, capsys)
    assert all(f"{opt} " in groups["input"] for opt in INPUT_OPTIONS), groups["input"]
    others = "".join(text for title, text in groups.items() if title != "input")
    assert not any(f"  {opt} " in others or f"  {opt}," in others for opt in INPUT_OPTIONS)


def test_a_behave_root_finds_its_objects_folder_without_object_dir(tmp_path):
    from repho_ros.formats import load_any

    folder = behave_root(tmp_path)
    seq = load_any(folder)
    assert seq.meta["template_source"] == str(tmp_path / "objects" / "boxlong" / "boxlong_f1000.ply")
    assert np.ptp(seq.obj.mesh.vertices, axis=0) == pytest.approx([0.3, 0.3, 0.3])  # the fixture's box, not built in


def test_render_draws_a_camera_frame_input_in_the_refined_files_world(tmp_path):
    """The refined file was made with ``--floor 0.5`` (the camera is at the real floor's height, so that world's
    floor is 0.5 m too low and the body stands 0.5 m up); the input is drawn in that world, not re-estimated."""
    from repho_ros.cli.inputs import InputOptions
    from repho_ros.formats import load_any
    from repho_ros.formats.checks import FormatWarning
    from repho_ros.formats.world_override import WorldOverride
    from repho_ros.render.video import load_panels

    rest = Skeleton.mean_shape().pelvis_rest_m
    folder = behave_root(tmp_path)
    refined = load_any(folder, world_override=WorldOverride(camera_height_m=0.5))
    ref_path = save_sequence(refined, tmp_path / "refined.npz")
    (_, seq), (_, ref) = load_panels(folder, ref_path)
    assert np.allclose(seq.world_from_source, ref.world_from_source)
    assert np.allclose(seq.human.trans_m, ref.human.trans_m) and np.allclose(seq.obj.trans_m, ref.obj.trans_m)
    assert (seq.human.trans_m + rest)[:, 2] == pytest.approx(np.full(12, STAND_PELVIS_Z + 0.5), abs=0.02)
    ((_, alone),) = load_panels(folder)  # no refined file: the estimate puts the feet on z = 0
    assert (alone.human.trans_m + rest)[:, 2] == pytest.approx(np.full(12, STAND_PELVIS_Z), abs=0.02)
    with pytest.warns(FormatWarning, match="ignored"):
        load_panels(folder, ref_path, InputOptions(namespace=None, world=WorldOverride(camera_height_m=2.0)))


def test_batch_discovery_takes_the_object_dir_and_namespace(tmp_path):
    from msg_adapters.bagfile import write_sequence_bag
    from repho_ros.batch import discover, load_unit

    behave_root(tmp_path / "data")
    gt, other = standing_box_sequence(6), standing_box_sequence(6)
    gt.name, other.name = "clean", "other"
    write_sequence_bag(tmp_path / "data" / "pair.mcap", {"/repho/ground_truth": gt, "/repho/other": other}, 0)
    units = {u.name: u for u in discover([tmp_path / "data"])}
    assert units["Date03_Sub04_boxlong"].object_dir == str(tmp_path / "data" / "objects")
    assert units["other"].namespace == "/repho/other"  # the bag's only non-ground-truth sequence
    given = {u.name: u for u in discover([tmp_path / "data"], "/elsewhere", "/repho/ground_truth")}
    assert given["Date03_Sub04_boxlong"].object_dir == "/elsewhere"
    assert given["clean"].namespace == "/repho/ground_truth" and load_unit(given["clean"]).num_frames == 6


def test_a_bag_input_without_the_namespace_is_one_line_naming_what_it_has(tmp_path, capsys):
    from msg_adapters.bagfile import write_sequence_bag

    bag = write_sequence_bag(tmp_path / "b.mcap", {"/repho/kinematic": standing_box_sequence(6)}, 0)
    code = main(["bag", "import", str(bag), "--namespace", "/repho/refined", "--out", str(tmp_path / "c.mcap")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert (
        err[0]
        == f"repho bag: error: {bag} [--namespace]: no sequence under /repho/refined; the bag has /repho/kinematic"
    )
