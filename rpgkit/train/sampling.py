"""Where a reset world starts in its clip: uniform reference-state init, or failure-adaptive bins.

Uniform RSI (DeepMimic, ASAP) draws the start time uniformly over the clip. With few worlds most of
those starts replay parts the policy already masters, while the one hard second (a jump's landing,
a kick's swing) is seen rarely. The adaptive sampler (the idea of BeyondMimic/mjlab's ``adaptive``
mode) cuts every clip into bins of ``bin_s`` seconds, keeps an exponential moving average of how
many episodes failed in each bin per iteration, and draws start bins with probability

    p(b) = uniform_share / B_clip + (1 - uniform_share) * f(b) / sum_clip f

where ``f`` is the failure EMA spread a little backwards in time (``kernel``: a failure at bin b
also makes starts at b-1, b-2 likelier, so the policy arrives at the hard part with momentum),
plus ``floor`` so that clips without failures stay uniform. Within a bin the time is uniform.
All tensors live on the env's device; one sampler serves every clip of the library.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class StartSamplingConfig:
    """Start-state sampling of reset worlds.

    Attributes:
        mode: ``uniform`` (reference-state init over the whole clip) or ``adaptive`` (failure bins).
        bin_s: bin length [s].
        uniform_share: share of the probability spread uniformly over a clip's bins.
        ema: weight of the newest control step's failure counts in the moving average (0.002: a
            horizon of ~500 steps, about 20 PPO iterations).
        kernel: weights of the failure spread to the bin itself and the bins before it.
        floor: added to every bin's failure rate so untouched clips stay uniform.
    """

    mode: str = "uniform"
    bin_s: float = 1.0
    uniform_share: float = 0.2
    ema: float = 0.002
    kernel: tuple[float, ...] = (1.0, 0.5, 0.25)
    floor: float = 1e-3


class StartSampler:
    """Start times for reset worlds (see module docstring).

    Args:
        lengths: (C,) clip durations [s].
        cfg: the sampling settings.
        truncate: keep starts at least this far from the clip's end [s] (one control step).
    """

    MODES = ("uniform", "adaptive")

    def __init__(self, lengths: torch.Tensor, cfg: StartSamplingConfig, truncate: float, device) -> None:
        if cfg.mode not in self.MODES:
            from rpgkit.errors import RpgkitError

            raise RpgkitError(f"sampling.mode: unknown mode {cfg.mode!r}; valid modes: {list(self.MODES)}")
        self.cfg, self.device = cfg, device
        self.usable = (lengths.to(device).float() - truncate).clamp(min=0.0)  # (C,)
        self.num_bins = torch.clamp(torch.ceil(self.usable / cfg.bin_s), min=1).long()  # (C,)
        self.max_bins = int(self.num_bins.max())
        C, B = len(lengths), self.max_bins
        self.valid = torch.arange(B, device=device)[None, :] < self.num_bins[:, None]  # (C, B)
        self.failure = torch.zeros(C, B, device=device)  # EMA of failures per iteration in each bin
        self._fail_count = torch.zeros(C, B, device=device)

    # ------------------------------------------------------------------ sampling
    def probabilities(self) -> torch.Tensor:
        """(C, B) start-bin probabilities of each clip (rows sum to 1 over its bins)."""
        valid = self.valid.float()
        uniform = valid / valid.sum(-1, keepdim=True)
        if self.cfg.mode == "uniform":
            return uniform
        f = self._spread(self.failure) * valid + self.cfg.floor * valid
        adaptive = f / f.sum(-1, keepdim=True)
        u = self.cfg.uniform_share
        return u * uniform + (1 - u) * adaptive

    def sample(self, clips: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n,) start times [s] for worlds that start clips ``clips`` (n,)."""
        if len(clips) == 0:
            return torch.zeros(0, device=self.device)
        usable = self.usable[clips]
        if self.cfg.mode == "uniform":
            return torch.rand(len(clips), generator=generator, device=self.device) * usable
        p = self.probabilities()[clips]
        b = torch.multinomial(p, 1, generator=generator).squeeze(-1)
        u = torch.rand(len(clips), generator=generator, device=self.device)
        t = (b.float() + u) * self.cfg.bin_s
        return torch.minimum(t, usable)

    # ------------------------------------------------------------------ statistics
    def bin_of(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        b = torch.floor(times / self.cfg.bin_s).long()
        return torch.minimum(b.clamp(min=0), self.num_bins[clips] - 1)

    def record_failures(self, clips: torch.Tensor, times: torch.Tensor) -> None:
        """Count terminations of worlds on ``clips`` at reference ``times`` [s] in the bin where they happened."""
        if len(clips) == 0:
            return
        flat = clips * self.max_bins + self.bin_of(clips, times)
        self._fail_count.view(-1).index_add_(0, flat, torch.ones_like(times))

    def update(self) -> None:
        """Fold the counts since the last call into the failure EMA (once per control step)."""
        a = self.cfg.ema
        self.failure = (1 - a) * self.failure + a * self._fail_count
        self._fail_count.zero_()

    def _spread(self, f: torch.Tensor) -> torch.Tensor:
        # A failure at bin b raises the start odds of b, b-1, ... with the kernel's weights.
        out = torch.zeros_like(f)
        for k, w in enumerate(self.cfg.kernel):
            if k == 0:
                out += w * f
            else:
                out[:, :-k] += w * f[:, k:]
        return out

    def state_dict(self) -> dict:
        return {"failure": self.failure.clone()}

    def load_state_dict(self, state: dict) -> None:
        f = state["failure"].to(self.device)
        if f.shape != self.failure.shape:
            return  # another clip set: start the statistics afresh
        self.failure = f


class TransitionFailureEma:
    """Moving averages, per cell of a table, of the transitions counted there and of the failures among them.

    The two adaptive transition samplers keep one each: :class:`TargetSampler` per pair (source, target),
    :class:`SwitchTimeSampler` per (source clip, time bin). Counts of a control step are folded in by
    :meth:`update` with weight ``ema``; ``failures`` and ``transitions`` are the averages, ``rates`` their ratio.
    """

    def __init__(self, shape: tuple[int, int], ema: float, device) -> None:
        self.ema, self.device = ema, device
        self.failures = torch.zeros(shape, device=device)
        self.transitions = torch.zeros(shape, device=device)
        self._fail_count = torch.zeros(shape, device=device)
        self._trans_count = torch.zeros(shape, device=device)

    def rates(self) -> torch.Tensor:
        """Failure share of the recent transitions of each cell (0 where none happened)."""
        return self.failures / self.transitions.clamp(min=1e-6)

    def count_transitions(self, flat: torch.Tensor) -> None:
        """One transition in each cell of the flat (row-major) indices ``flat``."""
        self._trans_count.view(-1).index_add_(0, flat, torch.ones(len(flat), device=self.device))

    def count_failures(self, flat: torch.Tensor) -> None:
        self._fail_count.view(-1).index_add_(0, flat, torch.ones(len(flat), device=self.device))

    def update(self) -> None:
        """Fold the counts since the last call into the moving averages (once per control step)."""
        a = self.ema
        self.failures = (1 - a) * self.failures + a * self._fail_count
        self.transitions = (1 - a) * self.transitions + a * self._trans_count
        self._fail_count.zero_()
        self._trans_count.zero_()

    def state_dict(self) -> dict:
        return {"failures": self.failures.clone(), "transitions": self.transitions.clone()}

    def load_state_dict(self, state: dict) -> None:
        f, t = state["failures"].to(self.device), state["transitions"].to(self.device)
        if f.shape != self.failures.shape:
            return  # another skill or clip set: start the statistics afresh
        self.failures, self.transitions = f, t


class _TransitionStatistics:
    """What both adaptive transition samplers share: their :class:`TransitionFailureEma` ``stats``, its
    averages, the once-per-step fold and the state a snapshot saves."""

    stats: TransitionFailureEma

    @property
    def failures(self) -> torch.Tensor:
        return self.stats.failures

    @property
    def transitions(self) -> torch.Tensor:
        return self.stats.transitions

    def update(self) -> None:
        """Fold the counts since the last call into the moving averages (once per control step)."""
        self.stats.update()

    def state_dict(self) -> dict:
        return self.stats.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.stats.load_state_dict(state)


class TargetSampler(_TransitionStatistics):
    """Which skill a transition hands a world to: uniform ``m' ~ U(M)`` (the paper), or failure-adaptive.

    A uniform draw spends three quarters of the transitions on pairs the experts already master, while
    one hard pair (a punch stance into the sword's side lunge) is met as rarely as the easy ones. The
    adaptive sampler keeps, per ordered pair (a, b), moving averages of how many transitions a -> b
    happened and how many of them ended in a failure before the world's next transition or reset, and
    draws the target of a transition out of skill a with

        p(b | a) = uniform_share / M + (1 - uniform_share) * (r(a, b) + floor) / sum_b' (r(a, b') + floor)

    where ``r = failures / transitions`` is the pair's failure rate. The uniform share keeps every pair
    in training (and its rate measured). Failures after a transition are the pair's, so the start-bin
    sampler (:class:`StartSampler`) counts only failures of worlds that have not switched since reset:
    otherwise a lunge missed after a switch would raise reset starts at the lunge, which a world reset
    onto the reference passes easily.
    """

    MODES = ("uniform", "adaptive")

    def __init__(self, num_skills: int, mode: str, uniform_share: float, ema: float, floor: float,
                 device) -> None:
        from rpgkit.errors import RpgkitError

        if mode not in self.MODES:
            raise RpgkitError(f"rpg.target_sampling: unknown mode {mode!r}; valid modes: {list(self.MODES)}")
        for name, value, ok in (("target_uniform_share", uniform_share, 0.0 <= uniform_share <= 1.0),
                                ("target_ema", ema, 0.0 < ema <= 1.0), ("target_floor", floor, floor >= 0.0)):
            if not ok:
                raise RpgkitError(f"rpg.{name}: out of range, got {value} (share in [0, 1], ema in (0, 1], floor >= 0)")
        self.mode, self.uniform_share, self.floor = mode, uniform_share, floor  # ema: in ``stats``
        self.num_skills, self.device = num_skills, device
        self.stats = TransitionFailureEma((num_skills, num_skills), ema, device)  # [source, target]

    @property
    def adaptive(self) -> bool:
        return self.mode == "adaptive"

    def failure_rates(self) -> torch.Tensor:
        """(M, M) failure share of the recent transitions source -> target (0 where none happened)."""
        return self.stats.rates()

    def probabilities(self) -> torch.Tensor:
        """(M, M) target probabilities given the source (rows sum to 1)."""
        M = self.num_skills
        uniform = torch.full((M, M), 1.0 / M, device=self.device)
        if not self.adaptive:
            return uniform
        w = self.failure_rates().clamp(max=1.0) + self.floor
        total = w.sum(-1, keepdim=True)
        adaptive = torch.where(total > 0, w / total.clamp(min=1e-12), uniform)  # no failures yet: uniform
        u = self.uniform_share
        return u * uniform + (1 - u) * adaptive

    def sample(self, source: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n,) long target skills for transitions out of ``source`` (n,)."""
        if len(source) == 0:
            return source.clone()
        return torch.multinomial(self.probabilities()[source], 1, generator=generator).squeeze(-1)

    def record_transitions(self, source: torch.Tensor, target: torch.Tensor) -> None:
        if len(source):
            self.stats.count_transitions(source * self.num_skills + target)

    def record_failures(self, source: torch.Tensor, target: torch.Tensor) -> None:
        """Count terminations of worlds that tracked ``target`` since a transition out of ``source``."""
        if len(source):
            self.stats.count_failures(source * self.num_skills + target)



class SwitchTimeSampler(_TransitionStatistics):
    """When a transition happens: at the paper's constant rate, or more often where transitions fail.

    The paper draws a transition with probability ``p_trans`` at every control step, so the moments of
    a clip that leave the robot in a hard state for the next expert (a punch's lunge, the crouch of a
    jump) are left as rarely as the easy ones. The evaluator's Table II falls cluster there: for runs/rpg
    at 343 (on the training plant), every punch -> sword trial that left the punch between 2.36 and
    3.20 s failed, none of the 12 others (docs/training.md, "Phase 12"; it did not fix that pair).
    The adaptive mode keeps, per source clip ``c`` and bin ``b`` of ``bin_s`` seconds, moving averages of
    the transitions that left ``c`` in ``b`` and of those that failed before the world's next transition
    or reset, and switches with the per-step probability

        p(c, b) = p_trans * min(max_scale, u + (1 - u) * w(c, b) / mean_b' w(c, b')),   w = r + floor

    (``r`` = failures / transitions), so a clip's mean rate over its bins stays ``p_trans`` while its
    hard moments are left up to ``max_scale`` times as often. ``uniform`` is the paper's constant rate.
    """

    MODES = ("uniform", "adaptive")

    def __init__(self, lengths: torch.Tensor, p_trans: float, mode: str, bin_s: float, uniform_share: float,
                 ema: float, floor: float, max_scale: float, device) -> None:
        from rpgkit.errors import RpgkitError

        if mode not in self.MODES:
            raise RpgkitError(f"rpg.switch_timing: unknown mode {mode!r}; valid modes: {list(self.MODES)}")
        if not bin_s > 0 or not max_scale >= 1.0:
            raise RpgkitError(f"rpg.switch_timing_bin_s must be > 0 and rpg.switch_timing_max_scale >= 1, "
                              f"got {bin_s} and {max_scale}")
        self.mode, self.p_trans, self.bin_s = mode, p_trans, bin_s
        self.uniform_share, self.floor, self.max_scale = uniform_share, floor, max_scale  # ema: in ``stats``
        self.device = device
        lengths = lengths.to(device).float()
        self.num_bins = torch.clamp(torch.ceil(lengths / bin_s), min=1).long()  # (C,)
        C, B = len(lengths), int(self.num_bins.max())
        self.max_bins = B
        self.valid = torch.arange(B, device=device)[None, :] < self.num_bins[:, None]  # (C, B)
        self.stats = TransitionFailureEma((C, B), ema, device)  # [source clip, time bin]

    @property
    def adaptive(self) -> bool:
        return self.mode == "adaptive"

    def bin_of(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        b = torch.floor(times / self.bin_s).long()
        return torch.minimum(b.clamp(min=0), self.num_bins[clips] - 1)

    def scales(self) -> torch.Tensor:
        """(C, B) multiplier of ``p_trans`` in each bin (1 everywhere in ``uniform`` mode)."""
        valid = self.valid.float()
        if not self.adaptive:
            return valid
        w = self.stats.rates().clamp(max=1.0) + self.floor
        w = w * valid
        mean = w.sum(-1, keepdim=True) / valid.sum(-1, keepdim=True)
        rel = torch.where(mean > 0, w / mean.clamp(min=1e-12), valid)  # no failures yet: constant rate
        u = self.uniform_share
        return (u + (1 - u) * rel).clamp(max=self.max_scale) * valid

    def probabilities(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        """(N,) per-step transition probability of worlds tracking ``clips`` at reference ``times`` [s]
        (``rpgkit.motionlib.schedulers.transition`` draws with it)."""
        return (self.p_trans * self.scales()[clips, self.bin_of(clips, times)]).clamp(max=1.0)

    def record_transitions(self, clips: torch.Tensor, times: torch.Tensor) -> None:
        if len(clips):
            self.stats.count_transitions(clips * self.max_bins + self.bin_of(clips, times))

    def record_failures(self, clips: torch.Tensor, times: torch.Tensor) -> None:
        """Count terminations of worlds whose last transition left ``clips`` at ``times`` [s]."""
        if len(clips):
            self.stats.count_failures(clips * self.max_bins + self.bin_of(clips, times))

