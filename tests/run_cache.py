"""Recorded runs kept across the test sessions of one mutation run of the validator (scripts/mutate.py
sets MOCOSIM_TEST_RUN_CACHE for an area that declares `run_cache = true`).

A mutant of the validator cannot change a simulation: the area mutates only modules the run does not
call (run_scenario reads the scenario's claims, computed at load, and those are part of the key). So
each test session of a mutant can take the log a clean session recorded instead of running the
simulation again, which is most of the area's test time.

Strict on purpose, so that a cached log is never a different run:
- only clean sessions (no mutant under test) write; a mutant's session reads, and runs when it misses;
- the key is everything run_scenario's log depends on: the scenario document, its file, overrides and
  claims, the log's file name, every MOCOSIM_* setting but the caches' paths;
- a key whose clean runs gave two different logs or results (a test that patches the simulation,
  e.g. to inject a fault) is poisoned: never served, always run;
- a run with checkpoints, a resume or observers is never cached (its side effects are the test).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from pathlib import Path

_NOT_KEYED = {"MOCOSIM_CACHE", "MOCOSIM_TEST_CACHE", "MOCOSIM_TEST_RUN_CACHE", "MOCOSIM_CACHE_MAX"}


def _in_a_mutant() -> bool:
    return "__mutmut_" in os.environ.get("MUTANT_UNDER_TEST", "")


def _key(sc, log_name: str | None) -> str:
    from mocosim.pipeline import safe_yaml

    parts = {"doc": safe_yaml.dump(sc.doc), "file": str(sc.file), "log": log_name,
             "overrides": json.dumps(getattr(sc, "overrides", {}) or {}, sort_keys=True, default=str),
             "claims": json.dumps(sc.claims, sort_keys=True, default=str),
             "env": sorted((k, v) for k, v in os.environ.items() if k.startswith("MOCOSIM_") and k not in _NOT_KEYED)}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:32]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _publish(path: Path, data: bytes) -> None:
    """Write by rename, so that a reader in another process sees all of it or nothing."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def install(directory: Path) -> None:
    """Wrap mocosim.pipeline.run.run_scenario (before any test module imports it)."""
    import mocosim.pipeline.run as run
    from mocosim.pipeline.cosim.master import RunResult

    directory.mkdir(parents=True, exist_ok=True)
    real = run.run_scenario

    def run_scenario(sc, out_dir="logs", log_path=None, cache_dir=None, checkpoint_every_ns=None,
                     resume=None, observers=()):
        if checkpoint_every_ns is not None or resume is not None or observers:
            return real(sc, out_dir, log_path, cache_dir, checkpoint_every_ns, resume, observers)
        dest = Path(log_path) if log_path else run.default_log_path(sc, Path(out_dir))
        key = _key(sc, Path(log_path).name if log_path else None)
        log, meta = directory / f"{key}.mcap", directory / f"{key}.json"
        poisoned = directory / f"{key}.poisoned"
        if _in_a_mutant():
            if meta.is_file() and not poisoned.exists() and not Path(str(dest) + ".traceback.txt").exists():
                record = json.loads(meta.read_text())
                dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(log, dest)
                return dest, RunResult(**record["result"])
            return real(sc, out_dir, dest, cache_dir)
        path, result = real(sc, out_dir, dest, cache_dir)
        if result.traceback or not path.is_file():
            poisoned.touch()
            return path, result
        record = {"log": _digest(path), "result": {**dataclasses.asdict(result), "wall_s": 0.0}}
        if meta.is_file():
            if json.loads(meta.read_text()) != record:
                poisoned.touch()
        else:
            _publish(log, path.read_bytes())
            _publish(meta, json.dumps(record).encode())
        return path, result

    run.run_scenario = run_scenario
