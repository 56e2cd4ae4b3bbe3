"""End to end: scenarios through FMUs, against the in-process loop and the chapter's claims."""
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from mocosim.controllers.registry import BUILTIN_LAWS, BUILTIN_LAWS as LAWS, KINDS, PLANTS
from mocosim.controllers.robots import robot_spec
from mocosim.fmus.slave import build_block_fmu
from mocosim.pipeline.cli import main
from mocosim.pipeline.cosim.fmi import validate
from mocosim.pipeline.log.logreader import read_log
from mocosim.pipeline.reference_loop import run_in_process
from mocosim.pipeline.run import run_scenario
from mocosim.pipeline.scenario.expand import Scenario

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "scenarios"


@pytest.fixture(scope="module")
def ct_run(tmp_path_factory, cache):
    """The Python units (the in-process loop runs the same Blocks; tests/test_native.py compares
    the native ones with them)."""
    sc = Scenario.load(SCEN / "panda_computed_torque.yaml", ["backend=python"])
    path, res = run_scenario(sc, tmp_path_factory.mktemp("logs"), cache_dir=cache)
    return sc, path, res


def test_computed_torque_tracks_and_equals_the_in_process_loop(ct_run):
    sc, path, res = ct_run
    assert res.completed
    log = read_log(path)
    js = log.signal("/joint_states")
    ref = run_in_process(sc)
    assert np.array_equal(js.fields["position"], ref["q"])  # same maths, bit for bit through FMI
    err = log.signal("/controller/error")
    after = err.t >= 0.5
    assert np.abs(err.fields["position"][after]).max() < 1e-3
    # it really moved: the quintic spans ~0.5 rad per joint
    assert np.abs(js.fields["position"][-1] - js.fields["position"][0]).max() > 0.4


def test_pd_gravity_converges_to_the_set_point(tmp_path, cache):
    sc = Scenario.load(SCEN / "panda_pd_gravity.yaml")
    path, res = run_scenario(sc, tmp_path, cache_dir=cache)
    assert res.completed
    log = read_log(path)
    e = log.signal("/controller/error").fields["position"]
    assert np.abs(e[0]).max() > 0.15
    assert np.abs(e[-1]).max() < 1e-4
    q_goal = np.array(sc.resolved["trajectory"]["q_goal"])
    assert np.allclose(log.signal("/joint_states").fields["position"][-1], q_goal, atol=1e-4)


ALL_BLOCKS = [(kind, name) for kind, blocks in KINDS.items()
              for name in (BUILTIN_LAWS if kind == "law" else blocks)]


@pytest.mark.parametrize("kind, name", ALL_BLOCKS, ids=[f"{k}:{n}" for k, n in ALL_BLOCKS])
def test_every_fmu_we_build_passes_fmpy_validate_and_declares_dependencies(cache, kind, name):
    import fmpy

    path = build_block_fmu(KINDS[kind][name], robot_spec("ur5"), cache)
    assert validate(path) == []
    md = fmpy.read_model_description(str(path))
    cls = KINDS[kind][name]
    for out in md.outputs:
        assert out.dependencies is not None  # declared, so other masters see no spurious loops
        port = out.variable.name.split("[")[0]
        assert {d.name.split("[")[0] for d in out.dependencies} == set(cls.depends(port))


def test_plant_fmu_runs_under_fmpy_simulate(cache):
    import fmpy

    path = build_block_fmu(PLANTS["rigid"], robot_spec("planar2"), cache)
    res = fmpy.simulate_fmu(str(path), stop_time=0.5, output_interval=0.01,
                            start_values={"tau[1]": 1.0, "friction": 0}, output=["q[1]", "dq[1]"])
    # planar2 from rest under a constant torque: dq1 grows monotonically
    assert res["dq[1]"][-1] > 0.05 and np.all(np.diff(res["dq[1]"]) >= -1e-12)


def _cli(args):
    return CliRunner().invoke(main, args, catch_exceptions=False)


def test_cli_run_prints_the_log_path_last(tmp_path):
    r = _cli(["run", str(SCEN / "panda_pd_gravity.yaml"), "-o", str(tmp_path), "--set", "duration=0.05"])
    assert r.exit_code == 0, r.output
    last = r.output.strip().splitlines()[-1]
    assert last.endswith(".mcap") and Path(last).is_file()


def _write(tmp_path, doc):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


BASE = yaml.safe_load((SCEN / "panda_pd_gravity.yaml").read_text())


@pytest.mark.parametrize("patch, words", [
    ({"robto": "panda"}, ["unknown key 'robto'", "did you mean 'robot'"]),
    ({"robot": "pandas"}, ["robot", "unknown robot 'pandas'", "did you mean 'panda'"]),
    ({"controller": {"law": "pd_gravit"}}, ["controller.law", "did you mean 'pd_gravity'"]),
    ({"controller": {"law": "pd_gravity", "Kp": [1, 2, 3, 4, 5, 6]}}, ["controller.Kp", "7 numbers"]),
    ({"latency": {"actuator": "-2ms"}}, ["latency.actuator", ">= 0"]),
    ({"period": "fast"}, ["period", "duration such as"]),
    ({"duration": "1.0005 s"}, ["duration", "not a multiple"]),
    ({"trajectory": {"kind": "cubic"}}, ["trajectory.kind", "unknown trajectory"]),
    ({"controller": {"law": "pd_gravity", "Kpp": 3}}, ["controller.Kpp", "did you mean 'Kp'"]),
])
def test_cli_bad_input_exit_2_with_a_message(tmp_path, patch, words):
    doc = dict(BASE)
    doc.update(patch)
    r = _cli(["run", str(_write(tmp_path, doc)), "-o", str(tmp_path)])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    for w in words:
        assert w in r.output, r.output


def test_cli_missing_file_and_malformed_yaml(tmp_path):
    r = _cli(["run", str(tmp_path / "nope.yaml")])
    assert r.exit_code == 2 and "not found" in r.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: [panda\nperiod: 1ms\n")
    r = _cli(["run", str(bad)])
    assert r.exit_code == 2 and "malformed YAML" in r.output


def test_cli_run_that_diverges_exits_1_and_keeps_its_log(tmp_path):
    doc = dict(BASE)
    doc["guards"] = {"plant.dq": 0.05}
    r = _cli(["run", str(_write(tmp_path, doc)), "-o", str(tmp_path)])
    assert r.exit_code == 1, r.output
    log = read_log(r.output.strip().splitlines()[-1])
    assert log.complete and log.run["status"] == "ended_early" and "diverged" in log.run["reason"]


def test_cli_list_shows_robots_and_laws():
    r = _cli(["list"])
    for name in ["panda", "ur5", "planar2", "puma560", "pd_gravity", "computed_torque", "quintic", "sines"]:
        assert name in r.output
    marked = {line.split()[0] for line in r.output.splitlines() if line.endswith("[native]")}
    from mocosim.fmus.native import NATIVE_BLOCKS
    assert marked == set(NATIVE_BLOCKS["law"]) | set(NATIVE_BLOCKS["trajectory"]) | {"rigid"}
    from mocosim.controllers.registry import BUILTIN_LAWS as LAWS, TRAJECTORIES
    assert marked == set(LAWS) | set(TRAJECTORIES) | {"rigid"}  # every law, trajectory and the plant


def test_the_gate_suite_covers_every_scenario_and_every_law():
    suite = yaml.safe_load((SCEN / "suite.yaml").read_text())
    used = {r["scenario"] for r in suite["runs"]}
    shipped = {p.name for p in SCEN.glob("*.yaml") if p.name not in ("suite.yaml",)
               and not p.name.startswith(("batch_", "generic_"))}
    assert shipped <= used, shipped - used
    laws = {yaml.safe_load((SCEN / s).read_text())["controller"]["law"] for s in used}
    assert laws == set(LAWS), set(LAWS) - laws


def test_the_generic_example_runs_and_has_the_3d_robot(tmp_path):
    r = _cli(["run", str(SCEN / "generic_panda_pd.yaml"), "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    log = read_log(r.output.strip().splitlines()[-1])
    assert {"/joint_states", "/tf", "/robot_description", "/ctrl/V"} <= set(log.counts)
    assert log.counts["/ctrl/V"] == 501  # the controller runs at 2 ms
    q = log.signal("/joint_states").fields["position"]
    assert np.abs(q[-1] - np.array([0, -0.785, 0, -2.356, 0, 1.571, 0.785])).max() < 0.05


def test_the_readmes_python_example_runs(tmp_path, cache, monkeypatch, capsys):
    """The README's "From Python" block, as written (run from a copy of the repository's
    scenarios in a scratch folder)."""
    import re
    import shutil
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    code = re.search(r"## From Python.*?```python\n(.*?)```", (root / "README.md").read_text(), re.S).group(1)
    shutil.copytree(root / "scenarios", tmp_path / "scenarios")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    scope = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["result"].completed and scope["q"].shape == (1001, 7)
    assert "lyapunov_nonincreasing" in capsys.readouterr().out


def test_cli_conventions(tmp_path, cache, monkeypatch):
    """--version and -h; `run` prints only the log's path on stdout (its status on stderr), and
    the steps it made after --resume; `validate DIR` takes every log in it and `--json -` writes
    to stdout; `replay` without -o keeps nothing; a bad --set is blamed on --set."""
    import json
    import subprocess
    import sys

    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    r = CliRunner().invoke(main, ["--version"])
    assert r.exit_code == 0 and r.output.startswith("mocosim, version ")
    r = CliRunner().invoke(main, ["run", "-h"])
    assert r.exit_code == 0 and "Usage:" in r.output and "--checkpoint-every" in r.output
    env = {**__import__("os").environ, "MOCOSIM_CACHE": str(cache)}
    out = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(SCEN / "planar2_computed_torque.yaml"),
                          "--set", "duration=0.02", "--checkpoint-every", "10ms", "-o", str(tmp_path / "a")],
                         capture_output=True, text=True, env=env)
    assert out.returncode == 0 and out.stdout.count("\n") == 1 and out.stdout.strip().endswith(".mcap")
    assert "completed 20 steps" in out.stderr
    log = out.stdout.strip()
    ck = Path(log).with_suffix(".ckpt.json")
    out = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(SCEN / "planar2_computed_torque.yaml"),
                          "--set", "duration=0.02", "--resume", str(ck), "-o", str(tmp_path / "b")],
                         capture_output=True, text=True, env=env)
    assert out.returncode == 0 and "completed 10 steps" in out.stderr, out.stderr
    r = CliRunner().invoke(main, ["validate", str(tmp_path / "a"), "--json", "-"])
    rows = json.loads(r.output[r.output.index("["):r.output.rindex("]") + 1])
    assert [row["log"] for row in rows] == [log] and not (tmp_path / "-").exists()
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    r = CliRunner().invoke(main, ["replay", log], env={"MOCOSIM_CACHE": str(cache)})
    assert r.exit_code == 0 and "bit-identical" in r.output and list((tmp_path / "tmp").iterdir()) == []
    r = CliRunner().invoke(main, ["run", str(SCEN / "planar2_computed_torque.yaml"), "--set", "plant.q0.9=1"])
    assert r.exit_code == 2 and r.output.startswith("error: --set plant.q0.9: ")


def test_help_texts_are_whole_and_every_option_is_explained():
    """`mocosim -h` lists each command with its whole one-line help (click cuts a long one with
    '...'); every option of every command has a help text; completion is in the README."""
    import click
    from click.testing import CliRunner

    from mocosim.pipeline.cli import main

    out = CliRunner().invoke(main, ["-h"]).output
    listed = out[out.index("Commands:"):].splitlines()[1:]
    assert len(listed) == len(main.commands)
    for line in listed:
        assert line.strip() and not line.rstrip().endswith("..."), line
    for name, cmd in main.commands.items():
        for p in cmd.params:
            if isinstance(p, click.Option) and p.name != "help":
                assert p.help, (name, p.name)
    assert '_MOCOSIM_COMPLETE=bash_source mocosim' in (ROOT / "README.md").read_text()


def test_installed_as_the_mocosim_package_only(tmp_path):
    """The wheel holds mocosim/ (with controllers, fmus, pipeline, their data and C++ sources)
    and its metadata: no top-level controllers, fmus or pipeline package; from another folder
    `import mocosim` gives the version and the API, and `python -m mocosim.pipeline.cli` runs."""
    import subprocess
    import sys
    import zipfile

    if "[project]" not in (ROOT / "pyproject.toml").read_text():
        pytest.skip("not the repository: the installed layout mutmut runs in has no project to build")
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-v", "-w",
                          str(tmp_path), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    said = [x for x in (out.stdout + out.stderr).splitlines() if "Warning" in x or "would be ignored" in x]
    assert not said, said  # packaging that speaks clearly: no setuptools warning (license, data folders)
    (wheel,) = tmp_path.glob("mocosim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"mocosim", "mocosim-0.1.0.dist-info"}, tops
    for f in ("mocosim/__init__.py", "mocosim/pipeline/cli.py", "mocosim/controllers/data/puma560.yaml",
              "mocosim/fmus/native/plant.cpp", "mocosim/fmus/slave.py", "mocosim/pipeline/cosim/master.py",
              "mocosim/pipeline/cosim/fastloop.c", "mocosim/fmus/names.py",
              "mocosim/pipeline/scenario/expand.py", "mocosim/pipeline/validation/validate.py",
              "mocosim/pipeline/log/recorder.py", "mocosim/pipeline/batch/gate.py"):
        assert f in names, f
    # the wheel installed on its own (its dependencies from this environment): the package it
    # holds is the one imported, subpackages included, and it loads and validates nothing but itself
    target = tmp_path / "site"
    out = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target",
                          str(target), str(wheel)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    code = ("import mocosim, mocosim.pipeline.cosim.master, mocosim.pipeline.scenario.expand as e, "
            "mocosim.pipeline.validation.validate, mocosim.fmus.native as n; print(mocosim.__file__); "
            "print(e.__file__); print(n.__file__)")  # (fmus/native.py, not the folder of C++ sources beside it)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(target)})
    assert out.returncode == 0, out.stderr
    assert all(Path(line).is_relative_to(target) for line in out.stdout.split()), out.stdout
    code = "import mocosim, importlib.util as u; print(mocosim.__version__, callable(mocosim.run), " \
           "[u.find_spec(p) for p in ('pipeline', 'controllers', 'fmus')])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["0.1.0", "True", "[None,", "None,", "None]"], out
    out = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "--version"], capture_output=True, text=True,
                         cwd=tmp_path, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "mocosim, version 0.1.0"


def test_run_says_its_verdict_on_stderr_and_keeps_stdout_the_log_path(tmp_path, cache):
    """`mocosim run` validates the log it wrote: a line per check on stderr (the verdict and margin
    `validate` gives), stdout the log's path alone; exit 0 when every check holds, 1 when one fails
    (the shipped computed-torque scenario, and the same with 5 ms of actuator latency, which breaks
    [14.25]); --no-validate runs only; a failing `bounded` alone is a failure too."""
    import subprocess
    import sys

    from mocosim.pipeline.validation import validate as V

    env = {**os.environ, "MOCOSIM_CACHE": str(cache)}

    def run(*extra):
        p = subprocess.run([sys.executable, "-m", "mocosim.pipeline.cli", "run", str(SCEN / "panda_computed_torque.yaml"),
                            "-o", str(tmp_path), "--set", "duration=1", *extra], capture_output=True, text=True, env=env)
        assert p.stdout.count("\n") == 1 and p.stdout.strip().endswith(".mcap"), p.stdout
        return p.returncode, Path(p.stdout.strip()), p.stderr

    for extra, code in (((), 0), (("--set", "latency.actuator=5ms"), 1)):
        got, log, err = run(*extra)
        assert got == code, err
        report = V.validate_log(log)
        assert report.passed is (code == 0)
        lines = err.splitlines()
        assert f"validation of {log}:" in lines
        for c in report.results:
            line = next(x for x in lines if x.split()[1:2] == [c.check])
            assert line.split()[0] == ("FAIL" if c.passed is False else c.verdict)
            assert f"{c.margin:.3g}" in line
        assert lines[-1] == ("every check holds" if code == 0 else
                             f"{sum(c.passed is False for c in report.results)} of {len(report.results)} checks FAIL: "
                             + ", ".join(c.check for c in report.results if c.passed is False))
    got, log, err = run("--set", "latency.actuator=5ms", "--no-validate")
    assert got == 0 and "validation of" not in err and log.is_file()
    got, log, err = run("--set", "plant.tau_max=1e-9")  # saturating: the model's condition fails, alone
    assert got == 1 and err.splitlines()[-1] == "1 of 4 checks FAIL: bounded"


@pytest.mark.parametrize("name", ["paden_panja_filtered", "adaptive_computed_torque", "pd_feedforward", "quintic", "rigid"])
def test_list_name_describes_one_block(name):
    """`mocosim list LAW`: its ports and parameters with sizes, units and defaults (the Block
    declaration's), and for a law each default check under the claim it stands for (the chapter's,
    with its conditions; an installed law's own); an unknown name is exit 2 with a did-you-mean."""
    from mocosim.controllers.block import MODEL_PARAMS
    from mocosim.controllers.registry import LAWS, PLANTS, TRAJECTORIES
    from mocosim.pipeline.validation.claims import BOUNDED, chapter_claim

    cls = {**LAWS, **TRAJECTORIES, **PLANTS}[name]
    r = CliRunner().invoke(main, ["list", name])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert lines[0].startswith(f"### `{name}`: {cls.title}")
    for p in (*cls.inputs, *cls.outputs):
        assert any(x.startswith(f"| {'in' if p in cls.inputs else 'out'} `{p.name}` |") and f"| {p.unit} |" in x
                   for x in lines), p.name
    for p in cls.params:
        if p not in MODEL_PARAMS:
            row = next(x for x in lines if x.startswith(f"| `{p.name}` |"))
            assert f"`{p.default!r}`" in row and f"| {p.unit} |" in row, row
    if name in LAWS:
        claims = lines[lines.index("claims:") + 1:]
        listed = [c.strip() for x in claims for c in x[2:].split(":")[0].split(",")]
        assert sorted(listed) == sorted({*cls.claims, "bounded"})
        for check in {*cls.claims, "bounded"}:
            c = BOUNDED if check == "bounded" else chapter_claim(name, check)
            line = next(x for x in claims if check in x.split(":")[0])
            assert (f"{c.where} {c.says}; needs: {c.conditions}" if c else "the law's own claim") in line
    else:
        assert "claims:" not in lines
    bad = CliRunner().invoke(main, ["list", name[:-1] + "x"])
    assert bad.exit_code == 2 and f"did you mean '{name}'" in bad.output and "Traceback" not in bad.output


def test_the_python_api_has_batch_margin_and_gate(tmp_path, cache, monkeypatch):
    """mocosim.batch, .margin and .gate give what the commands print: the batch's rows (those of
    summary.csv), the gate's outcomes (as expected or not), the margin's bracket; mocosim.validate
    takes checks: settings as `validate --set` does."""
    import csv

    import mocosim

    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    shutil_copy = __import__("shutil").copy
    shutil_copy(SCEN / "planar2_computed_torque.yaml", tmp_path / "base.yaml")
    (tmp_path / "b.yaml").write_text(yaml.safe_dump({
        "name": "b", "bases": ["base.yaml"], "set": {"duration": 0.3},
        "sweep": {"grid": {"latency.actuator": ["0ms", "5ms"]}}}))
    rows = mocosim.batch(tmp_path / "b.yaml", tmp_path / "out", jobs=1)
    with open(tmp_path / "out" / "summary.csv") as f:
        table = list(csv.DictReader(f))
    assert sorted(r["id"] for r in rows) == sorted(r["id"] for r in table) and len(rows) == 2
    by_latency = {r["swept"]["latency.actuator"]: r for r in rows}
    assert by_latency["0ms"]["checks"]["error_dynamics"] == "pass"
    assert by_latency["5ms"]["checks"]["error_dynamics"] == "fail"
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"runs": [
        {"scenario": "base.yaml", "set": {"duration": 0.3}},
        {"scenario": "base.yaml", "name": "late", "set": {"duration": 0.3, "latency.actuator": "5ms"}}]}))
    outcomes = mocosim.gate(tmp_path / "s.yaml", tmp_path / "gate")
    assert [(o.name, o.ok) for o in outcomes][1] == ("late", False) and outcomes[0].ok
    m = mocosim.margin(tmp_path / "base.yaml", "latency.actuator", "error_dynamics", lo="0ms", hi="5ms",
                       resolution="1.25ms", overrides=["duration=0.3"], out_dir=tmp_path / "m")
    assert m.flipped and (m.verdict_lo, m.verdict_hi) == ("pass", "fail") and m.hi - m.lo <= 1.25e6  # [ns]
    log = by_latency["0ms"].get("log") or next((tmp_path / "out").rglob("*.mcap"))
    eps = {r.check: r for r in mocosim.validate(log, checks={"converges.eps": 1e-12, "converges.t_settle": 0.1}).results}
    assert eps["converges"].passed is False


def test_info_shows_the_runs_timing_and_overrides(tmp_path, cache):
    """`mocosim info`: the base period, the controller's own, both latencies, and the overrides the
    run was made with; a generic system has its latencies per connection."""
    sc = Scenario.load(SCEN / "planar2_computed_torque.yaml", ["duration=0.05", "latency.actuator=2.5ms",
                                                              "controller.period=2ms"])
    log, _ = run_scenario(sc, tmp_path, cache_dir=cache)
    r = CliRunner().invoke(main, ["info", str(log)])
    assert r.exit_code == 0, r.output
    assert "timing:    period 1 ms, controller every 2 ms, actuator latency 2.5 ms, sensor latency 0 ms" in \
        r.output.splitlines()
    assert "overrides: duration=0.05, latency.actuator=2.5ms, controller.period=2ms" in r.output.splitlines()
    log, _ = run_scenario(Scenario.load(SCEN / "generic_panda_pd.yaml", ["duration=0.01"]), tmp_path / "g",
                          cache_dir=cache)
    lines = CliRunner().invoke(main, ["info", str(log)]).output.splitlines()
    assert any(x.startswith("timing:    period 1 ms") and "actuator latency - (the generic form: per connection)" in x
               for x in lines), lines
    assert "overrides: duration=0.01" in lines


def test_the_getting_started_pictures_are_of_the_current_code():
    """docs/getting-started.md shows a screenshot and a verdict made by scripts/screenshots.py; the
    record beside them names the SHA-256 of what they show (the view's code, the scenario): a
    change there without new pictures fails here. The page quotes the verdict the script wrote."""
    import hashlib
    import json

    shots = json.loads((ROOT / "docs" / "img" / "screenshots.json").read_text())
    now = {s: hashlib.sha256((ROOT / s).read_bytes()).hexdigest() for s in shots["sources"]}
    assert shots["sources"] == now, "the view changed: run python scripts/screenshots.py"
    assert set(shots["sources"]) >= {"pipeline/view.py", "pipeline/view_content.py", shots["scenario"]}
    png = (ROOT / "docs" / "img" / "view_latency.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    page = (ROOT / "docs" / "getting-started.md").read_text()
    verdict = (ROOT / "docs" / "img" / "run_latency.txt").read_text().rstrip()
    assert verdict in page and "](img/view_latency.png)" in page
    assert verdict.splitlines()[-1].startswith("4 of 4 checks FAIL")


def test_the_editable_install_of_make_is_quiet(tmp_path):
    """`make demo` and `make test` install the package editable (Makefile's EDITABLE): setuptools' build of
    the editable wheel (PEP 660, the hook pip calls) prints no warning with the Makefile's settings, while
    without them it prints its notice on mapped folders (the test's control)."""
    import os
    import re
    import subprocess
    import sys

    if "[project]" not in (ROOT / "pyproject.toml").read_text():
        pytest.skip("not the repository: the installed layout mutmut runs in has no project to build")
    line = next(ln for ln in (ROOT / "Makefile").read_text().splitlines() if ln.startswith("EDITABLE :="))
    env_setting = re.match(r'EDITABLE := (\w+)="([^"]*)"', line)
    assert env_setting and "-e" in line.split()
    hook = f"from setuptools import build_meta; build_meta.build_editable({str(tmp_path)!r})"

    def build(extra_env):
        out = subprocess.run([sys.executable, "-c", hook], cwd=ROOT, capture_output=True, text=True, timeout=600,
                             env={**os.environ, **extra_env})
        assert out.returncode == 0, out.stderr[-2000:]
        return [x for x in (out.stdout + out.stderr).splitlines()
                if "Warning" in x or "InformationOnly" in x or "be careful" in x]

    # every warning shown, as pip's hook runner shows this one: the notice; with the Makefile's filter after: none
    assert any("be careful with folders" in x for x in build({"PYTHONWARNINGS": "always"}))
    assert env_setting.group(1) == "PYTHONWARNINGS"
    assert build({"PYTHONWARNINGS": "always," + env_setting.group(2)}) == []
