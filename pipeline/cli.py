"""`mocosim`: a thin shell over functions the tests call directly.

Exit codes: 0 done, 1 a run ended early (or a check failed), 2 bad input (never a traceback).
"""
from __future__ import annotations

import sys
from pathlib import Path

import click

from .errors import UserError


def _fail_user(exc: UserError):
    click.echo(f"error: {exc}", err=True)
    sys.exit(2)


class _Group(click.Group):
    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except UserError as exc:
            _fail_user(exc)


@click.group(cls=_Group)
def main():
    """Robot motion-control laws as FMI co-simulation units: run, record, validate, view."""


@main.command()
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out_dir", default="logs", show_default=True, help="Directory for the log.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set latency.actuator=2ms (repeatable).")
def run(scenario, out_dir, overrides):
    """Run one SCENARIO.yaml; the last line printed is the log's path."""
    from .run import run_scenario
    from .scenario import Scenario

    sc = Scenario.load(scenario, list(overrides))
    path, result = run_scenario(sc, out_dir)
    if result.completed:
        click.echo(f"completed {result.steps} steps in {result.wall_s:.2f} s "
                   f"({result.steps / max(result.wall_s, 1e-9):.0f} steps/s)")
    else:
        click.echo(f"{result.status} at t = {result.t_end_ns / 1e9:.6g} s: {result.reason}", err=True)
    click.echo(str(path))
    sys.exit(0 if result.completed else 1)


@main.command(name="list")
def list_cmd():
    """The built-in robots, laws and trajectories."""
    from controllers.registry import LAWS, PLANTS, TRAJECTORIES
    from controllers.robots import BUILTIN_ROBOTS

    click.echo("robots:")
    for name, (_, text) in BUILTIN_ROBOTS.items():
        click.echo(f"  {name:<22} {text}")
    click.echo("laws:")
    for name, cls in LAWS.items():
        click.echo(f"  {name:<22} {cls.title} {cls.equations}")
    click.echo("trajectories:")
    for name, cls in TRAJECTORIES.items():
        click.echo(f"  {name:<22} {cls.title}")
    click.echo("plants:")
    for name, cls in PLANTS.items():
        click.echo(f"  {name:<22} {cls.title} {cls.equations}")


if __name__ == "__main__":
    main()
