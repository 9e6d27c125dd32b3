"""`repho pretrain`: the corpus keeps out the suite and held-out seeds, failure-weighted clip draws, an exact
resume, the same run on local Ray actors, and a checkpoint that `repho refine` loads unchanged (tiny corpus)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from repho_ros.cli.main import main
from repho_ros.errors import InputError
from repho_ros.train.clip_sampler import FailureSampler
from repho_ros.train.corpus import HELDOUT_SEEDS, SUITE_SEEDS, build_corpus, corpus_seeds


def _actor(path, name="checkpoint.pt"):
    return torch.load(path / name, weights_only=False)["policies"]["forward"]["actor_state_dict"]


def _same(a, b) -> bool:
    return set(a) == set(b) and all(torch.equal(a[k], b[k]) for k in a)


def test_corpus_seeds_skip_the_suite_and_held_out_ranges():
    assert corpus_seeds(95, 7) == [100, 101, 102, 103, 104, 105, 106]  # 95-99 are suite seeds
    assert corpus_seeds(997, 5) == [997, 998, 999, 1100, 1101]  # 1000-1099 are held out
    clips = build_corpus([], 3)
    assert len(clips) == 12 * 3 * 2  # 12 kinds x 3 seeds x (gt, noisy)
    assert not any(c.seed in SUITE_SEEDS or c.seed in HELDOUT_SEEDS for c in clips)
    assert clips[0].clip_id == "lift_box_100_gt" and clips[1].clip_id == "lift_box_100_noisy"
    with pytest.raises(InputError, match="unknown kinds"):
        build_corpus(["juggle"], 1)


def test_failure_weighted_draws():
    s = FailureSampler(4, uniform_share=0.2, floor=0.05, decay=0.5)
    assert np.allclose(s.probabilities(), 0.25)  # unseen clips all count as failing
    s.report(0, 1.0)  # first readings replace the initial 1
    s.report(1, 0.5)
    s.report(2, 0.0)
    s.report(3, 0.0)
    # weights max(f, 0.05) = 1, 0.5, 0.05, 0.05 (sum 1.6): p = 0.8 w / 1.6 + 0.2 / 4
    assert np.allclose(s.probabilities(), [0.55, 0.30, 0.075, 0.075])
    s.report(1, 1.0)  # running rate 0.5 * 0.5 + 0.5 * 1.0
    assert s.failure[1] == pytest.approx(0.75)
    picked = s.choose(3, np.random.default_rng(0))
    assert len(set(picked.tolist())) == 3 and s.draws.sum() == 3


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Test preset (kick_ball 100, noisy and ground truth, 2 worlds each, 128 samples per round): two rounds
    at once, and one round then a resume to two under the shipped prior's file names (repho_ros/models/)."""
    root = tmp_path_factory.mktemp("pretrain")
    full, split = root / "full", root / "split"
    assert main(["pretrain", "--out", str(full), "--preset", "test", "--samples", "256", "--quiet"]) == 0
    assert main(["pretrain", "--out", str(split), "--preset", "test", "--samples", "128", "--quiet"]) == 0
    for run_name, shipped in (
        ("checkpoint.pt", "prior.pt"),
        ("resume.pt", "prior_resume.pt"),
        ("corpus.json", "prior_corpus.json"),
    ):
        (split / run_name).rename(split / shipped)
    assert main(["pretrain", "--out", str(split), "--preset", "test", "--samples", "256", "--resume", "--quiet"]) == 0
    return full, split


def test_pretrain_writes_the_prior_its_corpus_and_curves(runs):
    full, _ = runs
    for name in ("checkpoint.pt", "resume.pt", "corpus.json", "prior.json", "curves.csv", "curves.png"):
        assert (full / name).is_file(), name
    corpus = json.loads((full / "corpus.json").read_text())
    assert [c["id"] for c in corpus["clips"]] == ["kick_ball_100_noisy", "kick_ball_100_gt"]
    assert corpus["heldout_seeds"] == [1000, 1099] and corpus["suite_seeds"] == [0, 99]
    prior = json.loads((full / "prior.json").read_text())
    assert prior["samples"] == 256 and prior["rounds"] == 2 and prior["corpus"]["num_clips"] == 2
    rows = (full / "curves.csv").read_text().splitlines()
    assert len(rows) == 3 and "success/kick_ball" in rows[0]


def test_resume_continues_exactly(runs):
    full, split = runs
    assert _same(_actor(full), _actor(split, "prior.pt")) and not (split / "checkpoint.pt").exists()
    assert json.loads((split / "prior.json").read_text())["samples"] == 256


def test_refine_loads_the_pretrained_checkpoint_unchanged(runs):
    """The prior is the cpu preset's model: a refiner of that preset takes its weights, normaliser included."""
    from repho_ros.synth import generate
    from repho_ros.train.config import load_refine_config
    from repho_ros.train.refiner import Refiner

    full, _ = runs
    cfg, env_cfg = load_refine_config(
        "cpu", overrides={"refine": {"num_envs": 2, "init_policy": str(full / "checkpoint.pt")}}
    )
    refiner = Refiner(generate("kick_ball", 100), cfg, env_cfg, seed=0)
    assert _same(refiner.policies.actor("forward").state_dict(), _actor(full))
    assert float(refiner.policies.actor("forward").state_dict()["obs_normalizer.count"]) > 0


def test_a_resume_of_another_corpus_is_refused(runs, tmp_path):
    full, _ = runs
    corpus = json.loads((full / "corpus.json").read_text())
    corpus["clips"] = corpus["clips"][:1]
    other = tmp_path / "other"
    other.mkdir()
    for name in ("checkpoint.pt", "resume.pt"):
        (other / name).write_bytes((full / name).read_bytes())
    (other / "corpus.json").write_text(json.dumps(corpus))
    assert main(["pretrain", "--out", str(other), "--preset", "test", "--resume", "--quiet"]) == 2


@pytest.mark.slow  # Ray's start and two workers' imports: about 40 s on an idle 2-core machine
def test_pretrain_on_two_local_ray_actors_matches_in_process(runs, tmp_path):
    """Every slot has its own random streams: two Ray collectors give the in-process run's weights."""
    full, _ = runs
    out = tmp_path / "ray"
    assert (
        main(["pretrain", "--out", str(out), "--preset", "test", "--samples", "256", "--workers", "2", "--quiet"]) == 0
    )
    assert _same(_actor(out), _actor(full))
