"""A training run's log files, shared by the expert and the gating runner.

``RUN/config.yaml`` (what the run was, written atomically), ``RUN/metrics.csv`` (one row per iteration;
a row is appended, and the file is rewritten only when a new column appears) and ``RUN/tb/``
(TensorBoard scalars of the row's finite numbers).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import yaml

from rpgkit.atomic import atomic_path, write_text_atomic


class RunLog:
    """The log files of the run in ``run_dir``; TensorBoard tags get ``tb_prefix`` (e.g. ``"gating/"``)."""

    def __init__(self, run_dir: str | os.PathLike, tb_prefix: str = "") -> None:
        self.run_dir, self.tb_prefix = Path(run_dir), tb_prefix
        self._writer = None

    def write_config(self, doc: dict) -> None:
        """Write ``config.yaml`` and open TensorBoard (once)."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(self.run_dir / "config.yaml", yaml.safe_dump(doc, sort_keys=False))
        if self._writer is None:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self._writer = SummaryWriter(str(self.run_dir / "tb"))
            except ImportError:  # pragma: no cover - tensorboard is a dependency
                self._writer = None

    def append(self, row: dict, step: int) -> None:
        """Add one metrics row (columns missing from it stay empty) and its scalars at ``step``."""
        path = self.run_dir / "metrics.csv"
        header: list[str] = []
        if path.is_file() and path.stat().st_size > 0:
            with path.open() as f:
                header = next(csv.reader(f), [])
        new = [k for k in row if k not in header]
        if header and new:  # a new column appeared (e.g. the first losses): rewrite with the union
            with path.open() as f:
                rows = list(csv.DictReader(f))
            header = header + new
            with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
                wr = csv.DictWriter(f, fieldnames=header)
                wr.writeheader()
                wr.writerows(rows)
        with path.open("a", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=header or list(row), extrasaction="ignore")
            if not header:
                wr.writeheader()
            wr.writerow(row)
        if self._writer is not None:
            for k, v in row.items():
                if k != "iteration" and isinstance(v, (int, float)) and np.isfinite(v):
                    self._writer.add_scalar(f"{self.tb_prefix}{k}", v, step)

    def flush(self) -> None:
        if self._writer is not None:
            self._writer.flush()
