"""The shipped prior: inside the package, at most 20 MB, with its manifest, and the default start of `repho refine`
(`--init-policy none` trains from scratch, `--policy` is inference only) and `repho batch`."""

from __future__ import annotations

import json

import torch

from repho_ros.cli.main import build_parser
from repho_ros.cli.refine import budget_overrides
from repho_ros.train.checkpoint import SHIPPED_PRIOR, resolve_policy_path, shipped_prior_path
from repho_ros.train.config import load_refine_config


def test_the_prior_ships_inside_the_package_with_its_manifest():
    path = shipped_prior_path()
    assert path.is_file() and path.stat().st_size <= 20 * 1024 * 1024
    manifest = json.loads(path.with_name("prior.json").read_text())
    assert manifest["samples"] > 0 and manifest["commit"] and manifest["refine_preset"] == "cpu"
    assert manifest["corpus"]["heldout_seeds_kept_out"] == [1000, 1099]
    assert path.with_name("prior_resume.pt").is_file() and path.with_name("prior_corpus.json").is_file()


def test_refine_starts_from_the_shipped_prior_by_default():
    from repho_ros.train.refiner import Refiner
    from test.fixtures import standing_box_sequence

    over = budget_overrides(samples=64)
    over["refine"]["num_envs"] = 2
    cfg, env_cfg = load_refine_config("cpu", overrides=over)
    assert cfg.init_policy == SHIPPED_PRIOR and resolve_policy_path(cfg.init_policy) == shipped_prior_path()
    refiner = Refiner(standing_box_sequence(20), cfg, env_cfg, seed=0)
    shipped = torch.load(shipped_prior_path(), weights_only=False)["policies"]["forward"]["actor_state_dict"]
    loaded = refiner.policies.actor("forward").state_dict()
    assert all(torch.equal(loaded[k], shipped[k]) for k in shipped)


def test_none_trains_from_scratch_and_a_policy_is_inference_only():
    assert load_refine_config("cpu", overrides=budget_overrides(init_policy="none"))[0].init_policy == ""
    assert load_refine_config("cpu", overrides=budget_overrides(policy="x.pt"))[0].init_policy == ""
    assert load_refine_config("test")[0].init_policy == ""  # other networks: from scratch


def test_batch_passes_init_policy_to_every_sequence():
    from repho_ros.batch.task import RefineSettings

    args = build_parser().parse_args(["batch", "in", "--out", "o", "--init-policy", "none"])
    assert args.init_policy == "none"
    assert "init_policy" not in RefineSettings().as_dict()  # earlier batches' manifests still match
    assert RefineSettings(init_policy="none").as_dict()["init_policy"] == "none"
