"""ONNX export: parity with torch, metadata round trip, clear errors."""

from __future__ import annotations

import onnx
import pytest
import torch

from rpgkit.errors import RpgkitError
from rpgkit.policy.onnx import (
    OnnxPolicy,
    PolicyFileError,
    PolicyMetadata,
    export_onnx,
    onnx_parity,
    read_onnx_metadata,
)

# The paper's actor observation (Table I): 715 values.
OBS_TERMS = (
    ("joint_pos", 23),
    ("joint_vel", 23),
    ("root_ang_vel", 3),
    ("projected_gravity", 3),
    ("actions", 23),
    ("phase", 1),
    ("history", 304),
    ("ref_joint_pos", 23),
    ("ref_joint_vel", 23),
    ("ref_body_pos", 81),
    ("future_ref_joint_pos", 46),
    ("future_ref_body_pos", 162),
)


def expert_like_mlp(seed: int = 0) -> torch.nn.Module:
    """Same architecture as the experts: 715 -> 512 -> 256 -> 128 -> 23, ELU."""
    torch.manual_seed(seed)
    dims = (715, 512, 256, 128)
    layers: list[torch.nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:], strict=True):
        layers += [torch.nn.Linear(a, b), torch.nn.ELU()]
    layers.append(torch.nn.Linear(128, 23))
    return torch.nn.Sequential(*layers)


@pytest.fixture(scope="module")
def exported(tmp_path_factory, robot23):
    meta = PolicyMetadata.for_robot(robot23, kind="expert", obs_terms=OBS_TERMS, extra={"skill": "punch"})
    assert meta.obs_dim == 715
    net = expert_like_mlp()
    path = export_onnx(net, meta, tmp_path_factory.mktemp("onnx") / "expert.onnx")
    return net, meta, path


def test_onnx_matches_torch_within_1e5(exported):
    net, _, path = exported
    obs = torch.randn(64, 715, generator=torch.Generator().manual_seed(1)) * 2.0
    err = onnx_parity(net, path, obs)
    assert err < 1e-5, err
    # Not trivially zero: a different network must disagree.
    assert onnx_parity(expert_like_mlp(seed=3), path, obs) > 1e-3


def test_metadata_round_trip(exported, robot23):
    _, meta, path = exported
    back = read_onnx_metadata(path)
    assert back == meta
    assert back.joint_names == robot23.joint_names
    assert back.kp == tuple(float(k) for k in robot23.kp)
    assert back.action_scale == 0.25
    assert back.obs_terms[0] == ("joint_pos", 23)
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert props["joint_names"].split(",")[0] == "left_hip_pitch_joint"
    assert props["observation_sizes"].split(",")[6] == "304"


def test_runner_batch_and_single(exported):
    net, _, path = exported
    pol = OnnxPolicy(path)
    x = torch.randn(715)
    out = pol(x.numpy())
    assert out.shape == (1, 23)
    with torch.no_grad():
        assert abs(out[0] - net(x[None])[0].numpy()).max() < 1e-5


def test_metadata_validation(robot23):
    with pytest.raises(RpgkitError, match="valid kinds"):
        PolicyMetadata.for_robot(robot23, kind="boxing", obs_terms=OBS_TERMS)
    meta = PolicyMetadata.for_robot(robot23, kind="expert", obs_terms=(("x", 10),))
    with pytest.raises(RpgkitError, match="10 values"):
        PolicyMetadata(**{**meta.__dict__, "kp": (1.0,) * 10})
    with pytest.raises(RpgkitError, match="outputs 23 actions"):
        export_onnx(
            torch.nn.Sequential(torch.nn.Linear(10, 23)),
            PolicyMetadata(**{**meta.__dict__, "action_joint_names": meta.joint_names[:12]}),
            "/tmp/unused.onnx",
        )


def test_foreign_onnx_is_rejected(rpgkit_data):
    # ASAP's released policy has no rpgkit metadata: the error must say so and list what is there.
    path = rpgkit_data / "asap/policies/mimic_kick_level1.onnx"
    with pytest.raises(PolicyFileError, match="no rpgkit metadata"):
        read_onnx_metadata(path)
    with pytest.raises(PolicyFileError, match="file not found"):
        read_onnx_metadata(rpgkit_data / "asap/policies/nope.onnx")
