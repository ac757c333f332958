"""bf16 autocast of the PPO update with float32 output heads (rpgkit.train.precision)."""

import torch

from rpgkit.policy.checkpoint import build_actor
from rpgkit.train.precision import Float32Linear, keep_head_float32


def test_head_stays_float32_under_autocast_and_keeps_its_weights():
    torch.manual_seed(0)
    actor, critic = build_actor(715, 23, (64, 32), "elu", 0.3, True, critic_dim=836)
    before = {k: v.clone() for k, v in actor.state_dict().items()}
    keep_head_float32(actor), keep_head_float32(critic)
    keep_head_float32(actor)  # idempotent
    assert isinstance(actor.mlp[-1], Float32Linear) and isinstance(critic.mlp[-1], Float32Linear)
    assert sum(isinstance(m, Float32Linear) for m in actor.mlp) == 1
    after = actor.state_dict()
    assert after.keys() == before.keys() and all(torch.equal(before[k], after[k]) for k in before)

    x = torch.randn(256, 715)
    ref = actor.mlp(x)  # float32 throughout
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = actor.mlp(x)
        hidden = torch.nn.Sequential(*list(actor.mlp)[:-1])(x)
    assert hidden.dtype == torch.bfloat16  # the hidden layers do run in bf16 ...
    assert out.dtype == torch.float32  # ... the action mean comes out of a float32 matmul
    # bf16 hidden activations: the mean agrees with float32 to bf16's ~3 digits, not bit for bit
    torch.testing.assert_close(out, ref, atol=0.05, rtol=0.05)
    # and the rounding of the head's own product is gone: the same bf16 input gives the float32 product
    h = hidden.float()
    torch.testing.assert_close(out, torch.nn.functional.linear(h, actor.mlp[-1].weight, actor.mlp[-1].bias))


def test_bf16_is_fast_follows_the_cpu_flags(monkeypatch):
    from rpgkit.train import precision

    assert precision.bf16_is_fast("cuda:0")
    for avx512_bf16, amx, want in ((False, False, False), (True, False, True), (False, True, True)):
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda v=avx512_bf16: v)
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda v=amx: v)
        assert precision.bf16_is_fast("cpu") is want
