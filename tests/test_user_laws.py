"""Laws from the user's own package: examples/pd_feedforward (its own pyproject.toml, installed by
`make test`) declares a law and a Lyapunov function through entry points; mocosim lists it with its
origin, and it runs, records, validates, views, batches and gates like a built-in law. A package
whose entry point is broken is reported, never a crash."""
import json
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from mocosim.controllers import registry
from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError
from mocosim.pipeline.log import log_contract as LC
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario
from mocosim.pipeline.scenario.load import load_document
from mocosim.pipeline.validation import validate as V

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "pd_feedforward"


def test_the_example_package_is_installed_and_listed_with_its_origin():
    assert "pd_feedforward" in registry.LAWS, "make test installs examples/pd_feedforward"
    assert registry.LAWS.origin["pd_feedforward"] == "mocosim-pd-feedforward"
    assert registry.LAWS["pd_feedforward"].__module__ == "mocosim_pd_feedforward"
    assert "pd_feedforward" not in registry.BUILTIN_LAWS
    out = CliRunner().invoke(main, ["list"])
    line = next(x for x in out.output.splitlines() if x.strip().startswith("pd_feedforward"))
    assert out.exit_code == 0 and "(from mocosim-pd-feedforward)" in line and "[native]" not in line


@pytest.fixture(scope="module")
def example_log(tmp_path_factory, cache):
    log, res = run_scenario(Scenario.load(EXAMPLE / "scenario.yaml"), tmp_path_factory.mktemp("pdff"), cache_dir=cache)
    assert res.completed
    return log


def test_its_scenario_runs_and_validates_with_its_own_claims(example_log):
    report = V.validate_log(example_log)
    assert report.passed and report.judged == 3
    assert {r.source for r in report.results if r.check != "bounded"} == {"law package mocosim-pd-feedforward"}
    assert V.read_log(example_log).metadata[LC.BACKENDS]["controller"] == "python"  # no C++ twin


def test_its_claims_are_for_regulation_and_not_applicable_on_a_moving_reference(tmp_path, cache):
    sc = Scenario.load(EXAMPLE / "scenario.yaml", [
        "duration=0.5", "trajectory={kind: sines, amplitude: [[0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1], "
        "[0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0]], omega: 2.0}", "checks.converges.t_settle=0.25"])
    log, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    r = {x.check: x for x in V.validate_log(log).results}
    assert r["vdot_bound"].passed is None and "regulation (q_d constant)" in r["vdot_bound"].detail


def test_it_gates_views_and_batches(tmp_path, cache, monkeypatch, example_log):
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    out = CliRunner().invoke(main, ["gate", str(EXAMPLE / "suite.yaml"), "-o", str(tmp_path / "gate")])
    assert out.exit_code == 0 and "2 of 2 runs as expected" in out.output, out.output
    out = CliRunner().invoke(main, ["view", str(example_log), "--save", str(tmp_path / "v.rrd"), "--meshes", "none"])
    assert out.exit_code == 0 and (tmp_path / "v.rrd").stat().st_size > 10_000, out.output
    batch = {"name": "pdff_sweep", "bases": [str(EXAMPLE / "scenario.yaml")], "set": {"duration": 0.5},
             "sweep": {"grid": {"latency.actuator": ["0ms", "4.5ms"]}}}
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(batch))
    out = CliRunner().invoke(main, ["batch", str(tmp_path / "b.yaml"), "-o", str(tmp_path / "batch"), "-q"])
    assert out.exit_code in (0, 1) and (tmp_path / "batch" / "summary.csv").is_file(), out.output
    rows = (tmp_path / "batch" / "summary.csv").read_text().splitlines()
    assert len(rows) == 3


def test_a_declared_lyapunov_function_of_an_installed_package(tmp_path, cache):
    """The generic example's controller claims the package's pd_energy, V = E + 1/2 e^T Kp e: it holds with
    the gains it runs, and its V_dot identity fails with another Kd declared."""
    doc = load_document(ROOT / "scenarios" / "generic_panda_pd.yaml")
    gains = {"Kp": [300, 250, 300, 250, 40, 40, 20], "Kd": [30, 25, 30, 25, 4, 4, 2]}
    for kd, ok in ((gains["Kd"], True), ([60, 50, 60, 50, 8, 8, 4], False)):
        doc["claims"] = {"ctrl": {"lyapunov": "pd_energy", "Kp": gains["Kp"], "Kd": kd}}
        path = tmp_path / "g.yaml"
        path.write_text(yaml.safe_dump(doc))
        log, res = run_scenario(Scenario.load(path), tmp_path, cache_dir=cache)
        r = {x.check: x for x in V.validate_log(log).results}
        assert r["vdot_bound"].passed is ok and r["lyapunov_nonincreasing"].passed is True
        assert r["vdot_bound"].source == "declared: the Lyapunov function pd_energy (mocosim_pd_feedforward:pd_energy)"
    assert json.loads(V.read_log(log).attachments[LC.CLAIMS])["declared"]["lyapunov"] == \
        "mocosim_pd_feedforward:pd_energy"


def test_a_log_naming_a_function_no_installed_package_declares_is_refused(tmp_path, example_log):
    """A log is data: the function it names is looked up among the installed entry points, never imported."""
    from test_security import rewrite_log

    claims = {"declared": {"lyapunov": "os:system", "gains": {}}, "sources": {}, "constants": {}}
    meta = dict(V.read_log(example_log).metadata[LC.RUN_INFO], law="")
    crafted = rewrite_log(example_log, tmp_path / "x.mcap", metadata={LC.RUN_INFO: meta},
                          attachments={LC.CLAIMS: json.dumps(claims).encode()})
    with pytest.raises(UserError) as info:
        V.validate_log(crafted)
    assert "not installed here" in info.value.detail and info.value.file == str(crafted)


class _EP:
    def __init__(self, name, value, obj, dist="broken-pkg"):
        self.name, self.value, self._obj = name, value, obj
        self.dist = type("D", (), {"name": dist})()

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


def test_broken_law_packages_are_reported_not_fatal(monkeypatch):
    import importlib.metadata

    from mocosim.controllers.pd import PDGravity

    class Renamed(PDGravity):
        name = "other_name"

    eps = [_EP("boom", "boom:Law", ImportError("no module named boom")), _EP("notalaw", "x:y", object),
           _EP("pd_gravity", "x:PD", PDGravity), _EP("mine", "x:Renamed", Renamed)]
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: eps if group == registry.ENTRY_POINTS else [])
    laws = registry._Laws(registry.BUILTIN_LAWS)
    assert "boom" not in laws and set(laws) == set(registry.BUILTIN_LAWS)
    assert [e.split(":")[0] for e in laws.errors] == ["boom = boom", "notalaw = x", "pd_gravity = x", "mine = x"]
    assert "cannot be imported (ImportError" in laws.errors[0] and "not a subclass" in laws.errors[1]
    assert "already a law of mocosim" in laws.errors[2] and "named 'other_name'" in laws.errors[3]
    monkeypatch.setattr(registry, "LAWS", laws)
    import mocosim.pipeline.cli  # noqa: F401 (list reads registry.LAWS when called)
    out = CliRunner().invoke(main, ["list"])
    assert out.exit_code == 0 and "could not be taken: boom = boom:Law" in out.output
