"""mocosim: robot motion-control laws (W. Khalil and E. Dombre, *Modeling, Identification and
Control of Robots*, chapter 14) as FMI co-simulation units, recorded to MCAP, validated from
the logs, viewed in rerun.

The subpackages live in the repository's top-level folders (pyproject.toml `package-dir`):
`mocosim.controllers` (the laws, the plant, the trajectories: numerics only), `mocosim.fmus`
(their FMUs) and `mocosim.pipeline` (the master, the recorder, the validation, the CLI).

The API the command line is a shell over:

    import mocosim
    sc = mocosim.load_scenario("scenarios/panda_pd_gravity.yaml", ["duration=1"])
    log_path, result = mocosim.run(sc, "logs")
    report = mocosim.validate(log_path)
    q = mocosim.read_log(log_path).signal("/joint_states").fields["position"]
    tighter = mocosim.validate(log_path, checks={"converges.eps": 1e-4})   # judged again
    summaries = mocosim.batch("scenarios/batch_latency_sweep.yaml", "logs/sweep", jobs=2)
    m = mocosim.margin("scenarios/planar2_computed_torque.yaml", "latency.actuator", "error_dynamics")
    outcomes = mocosim.gate("scenarios/suite.yaml", "logs/gate", jobs=2)
"""
from __future__ import annotations

__all__ = ["__version__", "load_scenario", "run", "validate", "read_log", "batch", "margin", "gate"]


def load_scenario(path, overrides=()):
    """A scenario file with `--set`-style overrides ("key=value"): a `Scenario`."""
    from .pipeline.scenario.expand import Scenario

    return Scenario.load(path, list(overrides))


def run(scenario, out_dir="logs", **kwargs):
    """Run a scenario and record its log: (log path, RunResult). See pipeline.run.run_scenario."""
    from .pipeline.run import run_scenario

    return run_scenario(scenario, out_dir, **kwargs)


def validate(log_path, checks=None):
    """The chapter's claims judged from a log alone: a Report (pipeline.validation.validate).
    `checks` changes their settings over the scenario's, as `validate --set checks.<key>=VALUE`:

        mocosim.validate(log, checks={"converges.eps": 1e-4, "passivity": False})
    """
    from .pipeline.validation.validate import validate_log

    return validate_log(log_path, rejudge=checks)


def batch(batch_file, out_dir, jobs=1, force=False):
    """Run a sweep (a batch YAML) in `jobs` worker processes, validate every run: the summaries,
    one dict per finished run (the rows of summary.csv); report.md and the figures in `out_dir`.

        rows = mocosim.batch("scenarios/batch_latency_sweep.yaml", "logs/sweep", jobs=2)
        held = [r["id"] for r in rows if r["passed"]]
    """
    from pathlib import Path

    from .pipeline.batch.batch import run_batch

    return run_batch(Path(batch_file), Path(out_dir), jobs, force, quiet=True)[2]


def margin(scenario, key, claim, lo=None, hi=None, resolution=None, overrides=(), out_dir="logs/margin"):
    """Bisect a scenario key for the value where `claim` flips, beside the exact prediction where
    there is one: a MarginResult (boundary, predicted, probes; pipeline.batch.margin).

        m = mocosim.margin("scenarios/planar2_computed_torque.yaml", "latency.actuator", "error_dynamics",
                           hi="20ms")
        print(m.fmt(m.boundary), m.fmt(m.predicted))   # (a duration key in ns; fmt writes "3.2ms")
    """
    from pathlib import Path

    from .pipeline.batch.margin import find_margin

    return find_margin(Path(scenario), key, claim, lo, hi, resolution, list(overrides), Path(out_dir))


def gate(suite, out_dir="logs/gate", jobs=1):
    """Run a suite (scenarios with their expected verdicts), validate each run: a GateOutcome per
    run (ok, mismatches, report; pipeline.batch.gate).

        bad = [o.name for o in mocosim.gate("scenarios/suite.yaml", "logs/gate", jobs=2) if not o.ok]
    """
    from pathlib import Path

    from .pipeline.batch.gate import run_suite

    return run_suite(Path(suite), Path(out_dir), jobs=jobs)


def read_log(log_path):
    """A log's signals, metadata and attachments (pipeline.logreader)."""
    from .pipeline.log.logreader import read_log as _read

    return _read(log_path)


def __getattr__(name):
    """`__version__`, read from the installed distribution when first asked for (importlib.metadata
    costs every mocosim process tens of milliseconds at start-up otherwise)."""
    if name == "__version__":
        from importlib import metadata

        try:
            version = metadata.version("mocosim")
        except metadata.PackageNotFoundError:  # a source tree that is not installed
            version = "0+unknown"
        globals()["__version__"] = version
        return version
    raise AttributeError(f"module 'mocosim' has no attribute {name!r}")
