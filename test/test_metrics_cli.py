"""``repho eval``: file/directory matching, tables, JSON/CSV outputs and one-line errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from repho_ros.cli.eval import method_names
from repho_ros.cli.main import main
from repho_ros.data.io_repho import save_sequence
from repho_ros.metrics import METRIC_KEYS
from test.test_metrics_scenes import palm_box


@pytest.fixture
def dirs(tmp_path):
    """GT dir with two sequences; 'good' reconstructions = GT; 'low' ones with the box 2 cm lower."""
    cfg = tmp_path / "metrics.yaml"
    cfg.write_text("body_points: 3000\nobject_points: 1000\ncontact_thresh_m: 0.0001\n")
    out = {"cfg": cfg}
    for kind, drop in (("gt", 0.0), ("good", 0.0), ("low", 0.02)):
        d = tmp_path / kind
        for name, n in (("seq_a", 6), ("seq_b", 10)):
            seq = palm_box(n, drop)
            if kind == "low" and name == "seq_b":
                seq.valid[7:] = False  # its rollout failed late
            save_sequence(seq, d / f"{name}.npz")
        out[kind] = d
    (out["gt"] / "objects").mkdir()  # not sequences: ignored when matching
    (out["gt"] / "notes.txt").write_text("x")
    return out


def test_eval_directories_tables_json_csv(dirs, tmp_path, capsys):
    js, cs = tmp_path / "res" / "out.json", tmp_path / "out.csv"
    rc = main(
        [
            "eval",
            "--gt",
            str(dirs["gt"]),
            "--pred",
            str(dirs["good"]),
            "--pred",
            str(dirs["low"]),
            "--json",
            str(js),
            "--csv",
            str(cs),
            "--config",
            str(dirs["cfg"]),
            "--quiet",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "Table 2" in text and "| good |" in text and "| low |" in text
    res = json.loads(js.read_text())
    assert list(res) == ["good", "low"]
    assert all(tuple(v) == METRIC_KEYS for v in res.values())
    assert res["good"]["CD-H"] == pytest.approx(0, abs=1e-9) and res["good"]["ContRate-h"] == 1.0
    assert res["low"]["ContDist-h"] == pytest.approx(2.0, abs=1e-6)
    # low: seq_a fully successful (6 frames count: the whole sequence), seq_b's 7-frame run is
    # under 2 s (ignored) -> SR-B 1/2, SR-F (6 + 0) / 16 frames
    assert res["low"]["SR-B"] == 0.5 and res["low"]["SR-F"] == pytest.approx(6 / 16)
    rows = list(csv.DictReader(cs.open()))
    assert [(r["table"], r["method"]) for r in rows] == [
        ("table1", "good"),
        ("table1", "low"),
        ("table2", "good"),
        ("table2", "low"),
    ]
    assert rows[0]["evaluated_frames"] == "16" and rows[2]["evaluated_frames"] == "13"  # intersection
    assert float(rows[3]["ContDist-h"]) == pytest.approx(2.0, abs=1e-6)


def test_eval_single_files_and_null_for_undefined(dirs, tmp_path, capsys):
    js = tmp_path / "one.json"
    pred = dirs["good"] / "seq_a.npz"
    assert (
        main(
            [
                "eval",
                "--gt",
                str(dirs["gt"] / "seq_a.npz"),
                "--pred",
                str(pred),
                "--pred",
                str(pred),
                "--json",
                str(js),
                "--config",
                str(dirs["cfg"]),
                "--quiet",
            ]
        )
        == 0
    )
    res = json.loads(js.read_text())
    assert list(res) == ["seq_a", "seq_a-2"]  # names made unique
    assert res["seq_a"]["Pen"] == 0.0
    capsys.readouterr()
    # A floor box never leaves the ground: ObjFloat is undefined -> null.
    from test.fixtures import standing_box_sequence

    save_sequence(standing_box_sequence(5), tmp_path / "floor.npz")
    assert (
        main(
            [
                "eval",
                "--gt",
                str(tmp_path / "floor.npz"),
                "--pred",
                str(tmp_path / "floor.npz"),
                "--json",
                str(js),
                "--config",
                str(dirs["cfg"]),
                "--quiet",
            ]
        )
        == 0
    )
    assert json.loads(js.read_text())["floor"]["ObjFloat"] is None


def test_eval_errors_are_one_line_exit_2(dirs, tmp_path, capsys):
    save_sequence(palm_box(4), tmp_path / "short" / "seq_a.npz")
    rc = main(
        [
            "eval",
            "--gt",
            str(dirs["gt"] / "seq_a.npz"),
            "--pred",
            str(tmp_path / "short" / "seq_a.npz"),
            "--config",
            str(dirs["cfg"]),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "frames" in err and len(err.splitlines()) == 1
    (tmp_path / "partial").mkdir()
    save_sequence(palm_box(6), tmp_path / "partial" / "seq_a.npz")
    rc = main(["eval", "--gt", str(dirs["gt"]), "--pred", str(tmp_path / "partial"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "seq_b" in err and len(err.splitlines()) == 1
    rc = main(["eval", "--gt", str(tmp_path / "nope.npz"), "--pred", str(dirs["good"]), "--quiet"])
    assert rc == 2 and "not found" in capsys.readouterr().err


def test_outputs_not_written_on_error(dirs, tmp_path):
    js = tmp_path / "keep.json"
    js.write_text("{}")
    main(["eval", "--gt", str(dirs["gt"]), "--pred", str(tmp_path / "missing"), "--json", str(js), "--quiet"])
    assert js.read_text() == "{}"


def test_method_names_unique(tmp_path):
    a = tmp_path / "x" / "run.npz"
    b = tmp_path / "y" / "run.npz"
    assert method_names([a, b, a]) == ["run", "run-2", "run-3"]
    assert np.unique(method_names([a, b])).size == 2
