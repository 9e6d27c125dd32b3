"""The refiner: rsl_rl PPO wiring, ablation switches, exact resume, refined output (tiny budgets)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from repho_ros.errors import InputError
from repho_ros.train.config import ABLATIONS, load_refine_config
from repho_ros.train.refiner import Refiner
from test.fixtures import small_refine_configs, standing_box_sequence

_cfgs = small_refine_configs


@pytest.fixture(scope="module")
def seq():
    return standing_box_sequence(40)


def _weights(refiner):
    return {n: {k: v.clone() for k, v in alg.get_policy().state_dict().items()} for n, alg in refiner.policies.items()}


def test_iteration_collects_the_configured_samples_and_reports_to_the_buffer(seq):
    cfg, env_cfg = _cfgs()
    r = Refiner(seq, cfg, env_cfg, seed=0)
    st = r.iterate()
    # test preset: 4 worlds x 8 steps per direction, two directions
    assert st["samples"] == 2 * 4 * 8 and r.samples == 64
    assert sum(r.buffer.start_counts["forward"]) >= 4 and sum(r.buffer.start_counts["backward"]) >= 4
    assert r.directions == ("forward", "backward") and r.policies.for_direction(
        "forward"
    ) is not r.policies.for_direction("backward")


def test_ablation_switches_change_what_is_trained(seq):
    naive = Refiner(seq, *_cfgs("naive"), seed=0)
    assert naive.directions == ("forward",)
    assert naive.buffer.cfg.adaptive_sampling is False and naive.buffer.cfg.kinematic_updates == "off"
    shared = Refiner(seq, *_cfgs("dual_shared"), seed=0)
    assert shared.policies.for_direction("forward") is shared.policies.for_direction("backward")
    assert shared.policies.names == ["shared"] and len(shared.policies) == 1
    init_only = Refiner(seq, *_cfgs("dual_init_only"), seed=0)
    for _ in range(3):
        init_only.iterate()
    assert init_only.buffer.coverage() > 0  # states are stored (and used as starts) ...
    assert init_only.reference is init_only.base_reference  # ... but never tracked as targets
    full = Refiner(seq, *_cfgs("full"), seed=0)
    for _ in range(3):
        full.iterate()
    assert full.buffer.slots.filled().any() and full.fidelity is not None  # start slots, scored vs the input
    # (its targets change only by better segments of one rollout: test_train_updates.py)
    assert set(ABLATIONS) == {"naive", "adaptive", "adaptive_updates", "dual_init_only", "dual_shared", "full"}


def test_ablation_rows_do_not_depend_on_the_preset(tmp_path):
    """A row sets all three switches; 'preset' keeps the preset's own (here a forward-only one)."""
    path = tmp_path / "refine.yaml"
    path.write_text(
        "fwd:\n  refine:\n    dual: 'off'\n    buffer: {adaptive_sampling: false, kinematic_updates: 'off'}\n"
    )
    own, _ = load_refine_config("fwd", str(path))
    assert (own.dual, own.buffer.adaptive_sampling, own.buffer.kinematic_updates) == ("off", False, "off")
    full, _ = load_refine_config("fwd", str(path), ablation="full")
    assert (full.dual, full.buffer.adaptive_sampling, full.buffer.kinematic_updates) == ("two", True, "init_target")
    init_only, _ = load_refine_config("fwd", str(path), ablation="dual_init_only")
    assert (init_only.dual, init_only.buffer.adaptive_sampling, init_only.buffer.kinematic_updates) == (
        "two",
        True,
        "init",
    )
    with pytest.raises(InputError, match="unknown ablation"):
        load_refine_config("fwd", str(path), ablation="fastest")
    # an override applies after the row; one outside refine. / env. is refused, not dropped
    uniform, _ = load_refine_config("fwd", str(path), "full", {"refine": {"buffer": {"adaptive_sampling": False}}})
    assert (uniform.dual, uniform.buffer.adaptive_sampling) == ("two", False)
    with pytest.raises(InputError, match=r"refine\. or env\., got \['buffer'\]"):
        load_refine_config("fwd", str(path), "full", {"buffer": {"adaptive_sampling": False}})


def test_training_changes_the_policy_and_is_seeded(seq):
    cfg, env_cfg = _cfgs(max_samples=128)
    a, b = Refiner(seq, cfg, env_cfg, seed=3), Refiner(seq, cfg, env_cfg, seed=3)
    w0 = _weights(a)
    a.run()
    b.run()
    wa, wb = _weights(a), _weights(b)
    changed = any(not torch.equal(w0["forward"][k], wa["forward"][k]) for k in w0["forward"])
    assert changed
    assert all(torch.equal(wa[n][k], wb[n][k]) for n in wa for k in wa[n])


def test_resume_equals_uninterrupted(seq, tmp_path):
    cfg, env_cfg = _cfgs(max_samples=4 * 64, checkpoint_interval_iterations=2)
    full = Refiner(seq, cfg, env_cfg, seed=5)
    full.run(checkpoint_path=tmp_path / "full.pt")
    half_cfg, _ = _cfgs(max_samples=2 * 64, checkpoint_interval_iterations=2)
    first = Refiner(seq, half_cfg, env_cfg, seed=5)
    first.run(checkpoint_path=tmp_path / "half.pt")  # "killed" after the iteration-2 checkpoint
    resumed = Refiner(seq, cfg, env_cfg, seed=5)
    resumed.load(tmp_path / "half.pt")
    assert resumed.iteration == 2
    resumed.run()
    assert resumed.iteration == full.iteration == 4
    wf, wr = _weights(full), _weights(resumed)
    assert all(torch.equal(wf[n][k], wr[n][k]) for n in wf for k in wf[n])
    sf, sr = full.buffer.state_dict(), resumed.buffer.state_dict()
    assert all(np.array_equal(sf[k], sr[k]) for k in sf)


def test_refined_sequence_has_validity_and_success_rates(seq):
    r = Refiner(seq, *_cfgs(), seed=0)
    r.iterate()
    out, res = r.refine_sequence()
    assert out.num_frames == seq.num_frames and out.valid.dtype == bool
    assert res["SR-B"] in (0.0, 1.0) and 0.0 <= res["SR-F"] <= 1.0
    assert out.meta["SR-F"] == res["SR-F"] and out.obj.name == seq.obj.name
    if res["SR-B"] == 1.0:
        assert out.valid.all()
    # a standing reference with an untrained residual policy keeps most frames
    assert out.valid.mean() > 0.5


def test_bad_checkpoint_is_one_clear_error(seq, tmp_path):
    from repho_ros.errors import InputError

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    r = Refiner(seq, *_cfgs(), seed=0)
    with pytest.raises(InputError, match="bad.pt"):
        r.load(bad)


def test_a_backward_only_refiner_evaluates_its_own_direction(seq):
    cfg, env_cfg = _cfgs(eval_interval_iterations=1)
    r = Refiner(seq, cfg, env_cfg, seed=0, directions=("backward",))
    st = r.iterate()
    assert st["evaluated"] == 1 and 0.0 <= st["eval_sr_f"] <= 1.0


def test_choose_refined_prefers_higher_sr_f_then_coverage_then_the_last_policy():
    from repho_ros.train.snapshot import choose_refined

    last = ("last", "seq_last", {"SR-F": 0.4, "valid_fraction": 0.9})
    best = ("best@70", "seq_best", {"SR-F": 0.81, "valid_fraction": 0.85})
    assert choose_refined([last, best])[0] == "best@70"
    tie = ("best@70", "seq_best", {"SR-F": 0.4, "valid_fraction": 0.9})
    assert choose_refined([last, tie])[0] == "last"
    wider = ("best@70", "seq_best", {"SR-F": 0.4, "valid_fraction": 0.95})
    assert choose_refined([last, wider])[0] == "best@70"


def test_best_evaluated_policy_is_kept_checkpointed_and_used(seq, tmp_path):
    cfg, env_cfg = _cfgs(max_samples=64 * 4, eval_interval_iterations=1)
    r = Refiner(seq, cfg, env_cfg, seed=0)
    r.run()
    assert r.best is not None and 1 <= r.best.iteration <= r.iteration
    evals = [row for row in r.curves.rows if row["evaluated"]]
    assert r.best.sr_f == max(row["eval_sr_f"] for row in evals)
    # A snapshot that covered the whole clip in its evaluation beats a broken last policy.
    r.best.sr_f, r.best.frames, r.best.iteration = 1.0, seq.num_frames, 1
    with torch.no_grad():
        for p in r.policies.actor("forward").parameters():
            p.add_(torch.randn(p.shape, generator=torch.Generator().manual_seed(0)) * 5.0)
    live = _weights(r)["forward"]
    snap_state = r.best.actor_state
    seen = []

    def fake_assemble(*args, **kwargs):  # SR-F 1 only for the rollout run with the snapshot's weights
        state = r.policies.actor("forward").state_dict()
        seen.append(all(torch.equal(v, state[k]) for k, v in snap_state.items()))
        return seq.copy(), {"SR-F": float(seen[-1]), "valid_fraction": 1.0}

    import repho_ros.train.refiner as refiner_mod

    real = refiner_mod.assemble_refined
    refiner_mod.assemble_refined = fake_assemble
    try:
        out, result = r.refine_sequence()
    finally:
        refiner_mod.assemble_refined = real
    assert seen == [False, True] and result["policy"] == "best@1" and out.meta["policy"] == "best@1"
    assert all(torch.equal(v, _weights(r)["forward"][k]) for k, v in live.items())  # live weights restored
    r.save(tmp_path / "ck.pt")
    r2 = Refiner(seq, cfg, env_cfg, seed=0)
    r2.load(tmp_path / "ck.pt")
    assert r2.best.iteration == 1 and r2.best.sr_f == 1.0
    for k, v in r.best.actor_state.items():
        assert torch.equal(v, r2.best.actor_state[k])
    cfg_last, _ = _cfgs(final_policy="last")
    assert Refiner(seq, cfg_last, env_cfg, seed=0).refine_sequence()[1]["policy"] == "last"


def test_evaluation_names_the_rule_that_ended_it(seq):
    cfg, env_cfg = _cfgs()
    env_cfg.termination.min_root_height_m = 2.0  # the pelvis (~1 m) is always "too low"
    r = Refiner(seq, cfg, env_cfg, seed=0)
    ev = r.evaluate()
    assert ev["terminated"] and ev["failed_by"] == "root_height"
    assert ev["frames"] == 2 and ev["last_frame"] == 1  # the start state and the one failed step
    from repho_ros.train.progress import format_progress

    line = format_progress(
        {
            "iteration": 3,
            "samples": 100,
            "samples_per_s": 10.0,
            "mean_rollout_len": 1.0,
            "eval_sr_f": 0.0,
            "evaluated": 1,
            "eval_last_frame": 1,
            "eval_failed_by": "root_height",
            "coverage": 0.0,
            "eta_s": 5.0,
        }
    )
    assert "(ends f1 root_height)" in line


def test_a_tracker_node_progress_line_names_its_direction_and_buffer_time():
    from repho_ros.train.progress import format_progress

    stats = {"iteration": 2, "samples": 1500, "samples_per_s": 30.0, "mean_rollout_len": 4.0, "coverage": 0.25}
    line = format_progress(dict(stats, exchange_s=0.5), "backward")
    assert line.startswith("backward it     2 |      1.5k samples |     30 samples/s | ep len    4.0 | SR-F   -  ")
    assert line.endswith("| updated  25% | buffer 0.50 s | ETA --:--")
    assert format_progress(stats).startswith("it     2 |") and "buffer" not in format_progress(stats)
    line = format_progress(dict(stats, rest="f0-59 trial"))
    assert line.endswith("| updated  25% | rest f0-59 trial | ETA --:--") and "rest" not in format_progress(stats)


def test_init_policy_starts_training_from_a_pretrained_checkpoint(seq, tmp_path):
    from repho_ros.errors import InputError

    donor = Refiner(seq, *_cfgs(), seed=1)
    donor.iterate()
    path = donor.save(tmp_path / "pretrained.pt")
    cfg, env_cfg = _cfgs(init_policy=str(path))
    fresh = Refiner(seq, *_cfgs(), seed=0)
    started = Refiner(seq, cfg, env_cfg, seed=0)
    for name, weights in _weights(donor).items():
        got, other = _weights(started)[name], _weights(fresh)[name]
        assert all(torch.equal(weights[k], got[k]) for k in weights)
        assert not all(torch.equal(weights[k], other[k]) for k in weights)
    assert started.iteration == 0 and started.samples == 0  # weights only: a new run
    with pytest.raises(InputError, match="missing.pt"):
        Refiner(seq, *_cfgs(init_policy=str(tmp_path / "missing.pt")), seed=0)


def test_actor_average_is_the_hand_computed_moving_average():
    from repho_ros.train.snapshot import ActorAverage

    net = torch.nn.Linear(1, 1, bias=False)
    net.register_buffer("count", torch.tensor(0))
    avg = ActorAverage(0.9)
    for w, n in ((0.0, 1), (1.0, 2), (1.0, 3)):
        with torch.no_grad():
            net.weight.fill_(w)
        net.count.fill_(n)
        avg.update(net)
    # first update copies 0; then 0.9 * 0 + 0.1 * 1 = 0.1; then 0.9 * 0.1 + 0.1 * 1 = 0.19; counts are copied
    assert avg.state["weight"].item() == pytest.approx(0.19) and avg.state["count"].item() == 3
    with avg.loaded(net):
        assert net.weight.item() == pytest.approx(0.19)
    assert net.weight.item() == 1.0  # the live weights are back
    with pytest.raises(ValueError, match="decay"):
        ActorAverage(1.0)


@pytest.mark.slow
def test_averaged_actor_is_evaluated_snapshotted_and_resumed(seq, tmp_path):
    cfg, env_cfg = _cfgs(
        max_samples=4 * 64, eval_interval_iterations=1, average_decay=0.5, checkpoint_interval_iterations=2
    )
    r = Refiner(seq, cfg, env_cfg, seed=0)
    w0 = _weights(r)["forward"]
    r.iterate()
    w1 = _weights(r)["forward"]
    key = next(k for k in w1 if w1[k].dtype.is_floating_point and not torch.equal(w0[k], w1[k]))
    assert torch.equal(r.average.state[key], w1[key])  # first update: a copy
    r.iterate()
    w2 = _weights(r)["forward"]
    assert torch.allclose(r.average.state[key], 0.5 * w1[key] + 0.5 * w2[key])
    evals = [row for row in r.curves.rows if row["evaluated"]]
    assert all(0.0 <= row["eval_avg_sr_f"] <= 1.0 for row in evals)
    assert r.best.sr_f == max(max(row["eval_sr_f"], row["eval_avg_sr_f"]) for row in evals)
    # the snapshot holds the weights of the actor that earned it
    r.best.averaged = True
    assert r.best.name == f"best-avg@{r.best.iteration}"
    # resume: the average travels with the checkpoint, and a resumed run ends with the same one
    full = Refiner(seq, cfg, env_cfg, seed=0)
    full.run(checkpoint_path=tmp_path / "full.pt")
    half_cfg, _ = _cfgs(
        max_samples=2 * 64, eval_interval_iterations=1, average_decay=0.5, checkpoint_interval_iterations=2
    )
    Refiner(seq, half_cfg, env_cfg, seed=0).run(checkpoint_path=tmp_path / "half.pt")
    resumed = Refiner(seq, cfg, env_cfg, seed=0)
    resumed.load(tmp_path / "half.pt")
    assert all(torch.equal(v, resumed.average.state[k]) for k, v in r.average.state.items())  # r is at iteration 2 too
    resumed.run()
    assert resumed.iteration == full.iteration == 4
    assert all(torch.equal(v, resumed.average.state[k]) for k, v in full.average.state.items())
