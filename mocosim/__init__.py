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
"""
from __future__ import annotations

__all__ = ["__version__", "load_scenario", "run", "validate", "read_log"]


def load_scenario(path, overrides=()):
    """A scenario file with `--set`-style overrides ("key=value"): a `Scenario`."""
    from .pipeline.scenario.expand import Scenario

    return Scenario.load(path, list(overrides))


def run(scenario, out_dir="logs", **kwargs):
    """Run a scenario and record its log: (log path, RunResult). See pipeline.run.run_scenario."""
    from .pipeline.run import run_scenario

    return run_scenario(scenario, out_dir, **kwargs)


def validate(log_path):
    """The chapter's claims judged from a log alone: a Report (pipeline.validate)."""
    from .pipeline.validation.validate import validate_log

    return validate_log(log_path)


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
