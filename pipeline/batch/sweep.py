"""Batch files and their expansion into runs.

    name: latency_sweep
    base: panda_pd_gravity.yaml          # or `bases: [a.yaml, b.yaml]` (relative to this file)
    set: {duration: 2}                   # overrides for every run
    sweep:
      grid: {latency.actuator: [0ms, 5ms], controller.omega: [10, 20]}   # every combination
      zip: {plant.q0: [...], trajectory.q_goal: [...]}                    # lists walked together
      random:                                                             # seeded draws
        count: 8
        seed: 1
        params: {plant.model.payload.mass: {uniform: [0, 3]}, controller.model.param_error: {normal: [0, 0.05]}}
    report: {map: [latency.actuator, controller.omega], check: lyapunov_nonincreasing}
    record: full                         # each run's log kept; metrics: none (the verdicts and metrics
                                         # only, in DIR/results); failing: those of the runs that fail

Runs = bases x grid x zip rows x random draws. Each run's id is made of its base and its
values, readable, stable (the same values give the same id) and file-system safe (no path
separators, never `..`), with a short hash when it would be too long.
"""
from __future__ import annotations

import hashlib
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..errors import UserError
from ..scenario.load import read_yaml_mapping, validated


class Distribution(BaseModel):
    """A random sweep's distribution of one key: uniform or normal."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    uniform: tuple[float, float] | None = None
    normal: tuple[float, float] | None = None
    choice: list[Any] | None = None

    @model_validator(mode="after")
    def _one(self):
        if sum(x is not None for x in (self.uniform, self.normal, self.choice)) != 1:
            raise ValueError("give exactly one of uniform: [low, high], normal: [mean, std], choice: [...]")
        return self


class RandomSweep(BaseModel):
    """count random draws of keys from their distributions, seeded."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    count: int = Field(gt=0)
    seed: int = 0
    params: dict[str, Distribution]


class Sweep(BaseModel):
    """A sweep: a grid (every combination), zipped lists, or random draws."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    grid: dict[str, list[Any]] = {}
    zip: dict[str, list[Any]] = {}
    random: RandomSweep | None = None


class ReportSpec(BaseModel):
    """What the batch report shows: the stability map's two keys and its check."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    map: tuple[str, str] | None = None          # two swept keys for the stability map
    check: str | None = None                    # colour the map by this check (default: all checks)
    metric: str = "max_error_after_half"        # plotted against the swept values


class SweepClaim(BaseModel):
    """A claim about how a metric varies over the sweep, e.g. [14.28]: with a model error the
    tracking error falls as the gains grow (metric max_error_after_half decreases with
    controller.omega), checked within each group of runs that differ only in that key."""
    model_config = ConfigDict(extra="forbid", frozen=True)
    metric: str
    decreases_with: str
    why: str = ""


class BatchFile(BaseModel):
    """A batch file: its scenarios, sweep, report and claims about the sweep."""
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    claims: list[SweepClaim] = []
    name: str | None = None
    base: str | None = None
    bases: list[str] = []
    overrides: dict[str, Any] = Field(default_factory=dict, alias="set")
    sweep: Sweep = Sweep()
    report: ReportSpec = ReportSpec()
    record: Literal["full", "metrics", "failing"] = "full"  # which runs keep their logs


@dataclass(frozen=True)
class Job:
    """One expanded run: a base scenario and its overrides (swept values first)."""
    id: str
    base: Path
    swept: dict[str, Any]
    overrides: dict[str, Any] = field(default_factory=dict)
    record: str = "full"  # the batch file's `record`: which runs keep their logs

    def keeps_log(self, passed: bool) -> bool:
        """Whether this run's log is kept, given whether it passed."""
        return self.record == "full" or (self.record == "failing" and not passed)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "-".join(_fmt(x) for x in v)
    return str(v)


def run_id(base: str, swept: dict[str, Any]) -> str:
    """Readable, stable, safe: base__key=value__... (keys shortened to their last part)."""
    parts = [Path(base).stem] + [f"{k.split('.')[-1]}={_fmt(v)}" for k, v in swept.items()]
    text = "__".join(parts)
    text = re.sub(r"[^A-Za-z0-9_.=+-]+", "_", text).strip("._-") or "run"
    text = text.replace("..", "_")
    if len(text) > 120:
        digest = hashlib.sha256(repr(sorted(swept.items())).encode()).hexdigest()[:10]
        text = text[:100].rstrip("._-") + "__" + digest
    return text


def load_batch(path: Path) -> BatchFile:
    """A batch file, checked (UserError naming the file and the key)."""
    return validated(BatchFile, read_yaml_mapping(path, "batch file"), path)


def _draw(d: Distribution, rng: np.random.Generator):
    if d.uniform is not None:
        return float(rng.uniform(*d.uniform))
    if d.normal is not None:
        return float(rng.normal(*d.normal))
    return d.choice[int(rng.integers(len(d.choice)))]


MAX_RUNS = 100_000  # runs of one batch file


def expand(path: Path) -> tuple[BatchFile, list[Job]]:
    """All runs of a batch file, in a stable order, with unique ids."""
    path = Path(path)
    b = load_batch(path)
    bases = ([b.base] if b.base else []) + list(b.bases)
    if not bases:
        raise UserError("give `base` or `bases`", file=str(path), key="base")
    _check_size(b, len(bases), path)
    grid, zipped, draws = _combinations(b)
    jobs, seen = [], set()
    for base in bases:
        scen = Path(base) if Path(base).is_absolute() else path.parent / base
        if not scen.is_file():
            raise UserError(f"base scenario not found: {base}", file=str(path), key="base")
        for g, z, (i, r) in itertools.product(grid, zipped, list(enumerate(draws))):
            swept = {**g, **z, **r}
            # a draw is named by its index i, whatever it drew (two draws may repeat a value)
            jid = run_id(str(scen), {**g, **z}) + f"__draw={i}" if r else run_id(str(scen), swept)
            if jid in seen:
                raise UserError(f"two runs would get the id {jid!r}", file=str(path), key="sweep")
            seen.add(jid)
            jobs.append(Job(jid, scen, swept, {**b.overrides, **swept, "name": jid}, b.record))
    if not jobs:
        raise UserError("the sweep expands to no runs", file=str(path), key="sweep")
    check_jobs(path, jobs)
    return b, jobs


def _check_size(b: BatchFile, n_bases: int, path: Path) -> None:
    """No empty list; the number of runs at most MAX_RUNS, counted before any is listed (a few lines
    of YAML may ask for 10^12); zipped lists of one length."""
    for k, v in {**b.sweep.grid, **b.sweep.zip}.items():
        if not v:
            raise UserError("an empty list sweeps nothing", file=str(path), key=f"sweep.{k}")
    count = n_bases * math.prod(len(v) for v in b.sweep.grid.values()) * \
        (len(next(iter(b.sweep.zip.values()))) if b.sweep.zip else 1) * (b.sweep.random.count if b.sweep.random else 1)
    if count > MAX_RUNS:
        raise UserError(f"the sweep has {count} runs, more than {MAX_RUNS}: split it into batches", file=str(path),
                        key="sweep")
    lengths = {len(v) for v in b.sweep.zip.values()}
    if len(lengths) > 1:
        raise UserError(f"zipped lists must have one length, got {sorted(lengths)}", file=str(path), key="sweep.zip")


def _combinations(b: BatchFile) -> tuple[list[dict], list[dict], list[dict]]:
    """The grid's combinations, the zipped rows and the random draws (seeded), each [{}] when absent."""
    grid = [dict(zip(b.sweep.grid, combo)) for combo in itertools.product(*b.sweep.grid.values())] \
        if b.sweep.grid else [{}]
    zipped = [dict(zip(b.sweep.zip, row)) for row in zip(*b.sweep.zip.values())] if b.sweep.zip else [{}]
    draws: list[dict] = [{}]
    if b.sweep.random:
        rng = np.random.default_rng(b.sweep.random.seed)
        draws = [{k: _draw(d, rng) for k, d in b.sweep.random.params.items()}
                 for _ in range(b.sweep.random.count)]
    return grid, zipped, draws


def check_jobs(path: Path, jobs: list[Job]) -> None:
    """Every run's scenario loads (keys, values) before the first one starts: a typo in a swept
    key is one exit-2 message naming the batch file, the run and the key, not a batch of errors."""
    from ..scenario.expand import Scenario

    for job in jobs:
        try:
            Scenario.load(job.base, job.overrides)
        except UserError as exc:
            raise UserError(f"run {job.id}: {exc.detail}", file=str(path), key=exc.key) from None
