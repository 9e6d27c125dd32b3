"""Physical behaviour under zero residual actions (pure PD tracking of the reference)."""

from __future__ import annotations

import numpy as np
import torch

from repho_ros.sim import EnvConfig, Reference, SimConfig, TrackingEnv, build_model_for
from repho_ros.sim.scenes import holding_box_sequence
from test.fixtures import STAND_PELVIS_Z, standing_box_sequence


def _rollout(seq, preset="body", steps=None, grasp=True):
    hoi = build_model_for(seq, SimConfig(preset=preset, grasp_snap=grasp, grasp_squeeze_m=0.05 if grasp else 0.0))
    env = TrackingEnv(hoi, Reference.from_sequence(seq, hoi), EnvConfig(), num_envs=1, seed=0)
    env.reset_to([0], [0])
    zero = torch.zeros(1, env.num_actions)
    out = {"pelvis": [], "obj": [], "wrists": [], "contact": [], "done": [], "time_out": []}
    for _ in range(steps or seq.num_frames - 1):
        _, _, done, extras = env.step(zero)
        if done[0]:
            out["done"].append(True)
            out["time_out"].append(bool(extras["time_outs"][0]))
            break
        s = env.sensed
        out["pelvis"].append(s.body_pos[0, 0].copy())
        out["obj"].append(s.obj_pos[0].copy())
        out["wrists"].append(0.5 * (s.body_pos[0, 20] + s.body_pos[0, 21]))
        out["contact"].append(s.c[0].copy())
    return {k: np.array(v) for k, v in out.items()}


def test_standing_reference_keeps_the_body_up_for_5_s_and_the_box_at_rest():
    seq = standing_box_sequence(151)  # 5 s at 30 fps
    out = _rollout(seq)
    assert len(out["pelvis"]) == 149 and out["time_out"].tolist() == [True]  # only the clip end stops it
    assert np.abs(out["pelvis"][:, 2] - STAND_PELVIS_Z).max() < 0.02
    assert np.abs(out["pelvis"][:, :2]).max() < 0.05
    # the 30 cm box resting on the floor next to the body stays put (within 5 mm)
    assert np.linalg.norm(out["obj"] - seq.obj.trans_m[0], axis=1).max() < 0.005


def test_full_preset_stands_stably():
    out = _rollout(standing_box_sequence(31))
    full = _rollout(standing_box_sequence(31), preset="full")
    assert len(full["pelvis"]) == 29 and full["time_out"].tolist() == [True]
    np.testing.assert_allclose(full["pelvis"], out["pelvis"], atol=0.01)


def test_squeezed_box_lifts_with_the_hands():
    seq = holding_box_sequence(45, squeeze_m=0.01, lift_deg=40.0)
    out = _rollout(seq, steps=40)
    assert len(out["obj"]) == 40 and not out["done"].size
    rise = out["obj"][-1, 2] - out["obj"][0, 2]
    assert rise > 0.08  # the reference lifts the box by ~0.2 m; PD lag costs part of it
    offset = out["obj"] - out["wrists"]
    assert np.abs(offset - offset[0]).max() < 0.02  # the box moves with the hands
    assert out["contact"].min() == 1.0  # both hands press on it all the time


def test_box_between_open_hands_falls_without_the_grasp_retargeting():
    seq = holding_box_sequence(45, squeeze_m=-0.02, lift_deg=40.0)  # 2 cm gap to each palm
    out = _rollout(seq, steps=40, grasp=False)
    assert out["obj"][:, 2].min() < seq.obj.trans_m[0, 2] - 0.1
    assert out["contact"][:5].max() == 0.0


def test_grasp_retargeting_closes_open_hands_on_the_box_and_lifts_it():
    seq = holding_box_sequence(45, squeeze_m=-0.02, lift_deg=40.0)  # the same 2 cm gaps
    out = _rollout(seq, steps=40)  # snap onto the box + 5 cm grip in the arm targets
    assert len(out["obj"]) == 40 and not out["done"].size
    assert out["obj"][-1, 2] - out["obj"][0, 2] > 0.08  # lifted, as with a squeezed box
    assert out["contact"][2:].min() == 1.0
