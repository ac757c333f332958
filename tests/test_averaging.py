"""Checkpoint averaging (rpgkit.policy.averaging, `rpgkit train average`): the mean weights, the checks,
the range selection and a whole run folder written from a real (tiny) training run."""

from __future__ import annotations

import pytest
import torch
import yaml
from _train_helpers import SAMPLE, tiny_cfg
from test_gating_policy import expert_checkpoint
from typer.testing import CliRunner

from rpgkit.cli import app
from rpgkit.errors import RpgkitError
from rpgkit.policy import load_expert, load_experts
from rpgkit.policy.averaging import average_checkpoints, run_checkpoints
from rpgkit.policy.checkpoint import ExpertPolicy
from rpgkit.train.runner import train_experts


def _with_normalizer_stats(ck: dict, seed: int, iteration: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    sd = dict(ck["actor_state_dict"])
    sd["obs_normalizer._mean"] = torch.randn(sd["obs_normalizer._mean"].shape, generator=g)
    sd["obs_normalizer._var"] = torch.rand(sd["obs_normalizer._var"].shape, generator=g) + 0.5
    sd["obs_normalizer._std"] = sd["obs_normalizer._var"].sqrt()
    sd["obs_normalizer.count"] = torch.tensor(1000 * iteration)
    return {**ck, "actor_state_dict": sd, "iteration": iteration, "critic_state_dict": {"w": torch.zeros(1)},
            "optimizer_state_dict": {}, "obs_normalizer": {"mean": sd["obs_normalizer._mean"][0],
                                                           "std": sd["obs_normalizer._std"][0]}}


@pytest.fixture(scope="module")
def three(robot23):
    return [_with_normalizer_stats(expert_checkpoint("punch", s, robot23), s, it)
            for s, it in ((0, 10), (1, 30), (2, 20))]


def test_weights_and_normalizer_are_the_element_wise_mean(three):
    avg = average_checkpoints(three)
    sd = avg["actor_state_dict"]
    for key in ("mlp.0.weight", "mlp.2.bias", "obs_normalizer._mean", "obs_normalizer._var"):
        want = sum(ck["actor_state_dict"][key] for ck in three) / 3
        torch.testing.assert_close(sd[key], want, rtol=0, atol=1e-6)
    torch.testing.assert_close(sd["obs_normalizer._std"], sd["obs_normalizer._var"].sqrt())
    torch.testing.assert_close(avg["obs_normalizer"]["std"], sd["obs_normalizer._std"][0])
    assert int(sd["obs_normalizer.count"]) == 30000  # the newest checkpoint's, not a mean
    assert avg["iteration"] == 30 and avg["averaged_iterations"] == [10, 20, 30]
    assert "critic_state_dict" not in avg and "optimizer_state_dict" not in avg  # slim


def test_mean_of_one_network_is_that_network(three, robot23):
    one = three[1]
    avg = average_checkpoints([one, one, one])
    obs = torch.randn(16, ExpertPolicy(one).obs_dim)
    # equal up to float32 rounding of the mean
    torch.testing.assert_close(ExpertPolicy(avg)(obs), ExpertPolicy(one)(obs), rtol=0, atol=1e-5)


def test_the_mean_is_a_different_policy_than_its_sources(three):
    obs = torch.randn(16, ExpertPolicy(three[0]).obs_dim)
    a = ExpertPolicy(average_checkpoints(three))(obs)
    for ck in three:
        assert (ExpertPolicy(ck)(obs) - a).abs().max() > 1e-3


def test_checkpoints_of_other_experts_are_refused(three, robot23):
    kick = _with_normalizer_stats(expert_checkpoint("kick", 5, robot23), 5, 40)
    with pytest.raises(RpgkitError, match=r"b\.pt: field skill differs from a\.pt's"):
        average_checkpoints([three[0], kick], ["a.pt", "b.pt"])
    wide = _with_normalizer_stats(expert_checkpoint("punch", 6, robot23, hidden=(32, 32)), 6, 50)
    with pytest.raises(RpgkitError, match="field actor_hidden_dims differs"):
        average_checkpoints([three[0], wide])
    with pytest.raises(RpgkitError, match="no checkpoints"):
        average_checkpoints([])


def test_range_selection_and_its_errors(tmp_path):
    for it in (5, 10, 15, 20, 100):
        (tmp_path / f"model_{it}.pt").write_bytes(b"")
    (tmp_path / "latest.pt").write_bytes(b"")
    names = lambda ps: [p.name for p in ps]  # noqa: E731
    assert names(run_checkpoints(tmp_path, 10, 20)) == ["model_10.pt", "model_15.pt", "model_20.pt"]
    assert names(run_checkpoints(tmp_path, 0, 100, every=2)) == ["model_5.pt", "model_15.pt", "model_100.pt"]
    with pytest.raises(RpgkitError, match=r"30 <= it <= 90; saved iterations: 5..100 \(5 files\)"):
        run_checkpoints(tmp_path, 30, 90)
    with pytest.raises(RpgkitError, match="first > last"):
        run_checkpoints(tmp_path, 20, 10)


def test_cli_writes_a_run_folder_that_loads_and_never_replaces_one(tmp_path):
    run, out = tmp_path / "run", tmp_path / "elsewhere" / "avg"
    train_experts(SAMPLE, run, tiny_cfg().replace(iterations=3, save_interval=1), log=False)
    cli = CliRunner()
    res = cli.invoke(app, ["train", "average", "--run", str(run), "--from", "2", "--to", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "punch: mean of 2 checkpoints, iterations 2..3" in res.output
    experts = load_experts(out)
    assert set(experts) == {"punch"}
    src = [load_expert(run / "experts/punch" / f"model_{i}.pt") for i in (2, 3)]
    obs = torch.randn(4, src[0].obs_dim)
    got = experts["punch"](obs)  # a 2-checkpoint mean is neither checkpoint
    assert (got - src[0](obs)).abs().max() > 0 and (got - src[1](obs)).abs().max() > 0
    stored = yaml.safe_load((out / "config.yaml").read_text())
    assert stored["averaged"]["iterations"] == [2, 3] and stored["averaged"]["first"] == 2
    assert (out / stored["motions"]).resolve() == SAMPLE.resolve()  # absolute paths stay as they are
    # an existing folder (here: the source run itself) is refused, with nothing written
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    res = cli.invoke(app, ["train", "average", "--run", str(run), "--from", "2", "--to", "3", "--out", str(run)])
    assert res.exit_code == 2 and "already exists" in res.output
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before
    # a range with no checkpoints: one line, exit 2, no output folder
    bad = tmp_path / "bad"
    res = cli.invoke(app, ["train", "average", "--run", str(run), "--from", "50", "--to", "60", "--out", str(bad)])
    assert res.exit_code == 2 and "saved iterations: 1..3" in res.output
    assert not bad.exists() and not list(tmp_path.glob(".bad.*"))


def test_a_relative_motions_path_is_stored_relative_to_the_new_folder(tmp_path, monkeypatch):
    import shutil

    monkeypatch.chdir(tmp_path)
    shutil.copy(SAMPLE, tmp_path / "clip.npz")
    train_experts("clip.npz", "runs/a", tiny_cfg().replace(iterations=2, save_interval=1), log=False)
    assert yaml.safe_load(open("runs/a/config.yaml"))["motions"] == "../../clip.npz"
    res = CliRunner().invoke(app, ["train", "average", "--run", "runs/a", "--from", "1", "--to", "2",
                                   "--out", "elsewhere/deeper/b"])
    assert res.exit_code == 0, res.output
    stored = yaml.safe_load(open("elsewhere/deeper/b/config.yaml"))
    assert stored["motions"] == "../../../clip.npz" and stored["averaged"]["run"] == "../../../runs/a"
    assert set(load_experts("elsewhere/deeper/b")) == {"punch"}
