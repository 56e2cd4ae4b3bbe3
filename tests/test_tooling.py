"""The development tools' own logic: scripts/recheck_survivors.py picks the mutants to re-run from
mutmut's .meta files (the survivors, or with --unchecked those not run yet too, matching a pattern),
benchmarks/validate_memory.py measures a short and a long log and writes its record."""
import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = mod
    spec.loader.exec_module(mod)
    return mod


def test_recheck_picks_the_survivors_and_with_unchecked_the_mutants_not_run_yet(tmp_path):
    sys.path.insert(0, str(ROOT / "scripts"))
    rs = _module(ROOT / "scripts" / "recheck_survivors.py")
    (tmp_path / "a").mkdir()
    meta_a = tmp_path / "a" / "x.py.meta"
    meta_a.write_text(json.dumps({"exit_code_by_key": {"m.x_f__mutmut_1": 0, "m.x_f__mutmut_2": 1,
                                                       "m.x_f__mutmut_3": None, "m.x_g__mutmut_1": 0,
                                                       "m.x_g__mutmut_2": -9}}))
    meta_b = tmp_path / "b.py.meta"
    meta_b.write_text(json.dumps({"exit_code_by_key": {"m.x_h__mutmut_1": 1}}))  # nothing to re-run there
    assert rs._survivors(tmp_path, "*") == {meta_a: ["m.x_f__mutmut_1", "m.x_g__mutmut_1"]}
    assert rs._survivors(tmp_path, "*x_f*", unchecked=True) == {meta_a: ["m.x_f__mutmut_1", "m.x_f__mutmut_3"]}
    assert rs._survivors(tmp_path, "m.x_g*") == {meta_a: ["m.x_g__mutmut_1"]}
    assert rs._survivors(tmp_path, "x_g*") == {}  # a pattern matches the whole name (its `mocosim.` start too)
    record = tmp_path / "area.json"  # (the area's record: the verdicts of earlier runs, this copy's .meta aside)
    record.write_text(json.dumps({"commit": "c", "status": {"m.x_f__mutmut_1": "killed", "m.x_f__mutmut_3": "not checked",
                                                            "m.x_g__mutmut_1": "survived", "m.x_h__mutmut_1": "killed"}}))
    only = rs._open_in_record(record)
    assert only == {"mocosim.m.x_f__mutmut_3", "mocosim.m.x_g__mutmut_1"}
    meta_a.write_text(json.dumps({"exit_code_by_key": {f"mocosim.{k}": v for k, v in
                                                       json.loads(meta_a.read_text())["exit_code_by_key"].items()}}))
    assert rs._survivors(tmp_path, "*", unchecked=True, only=only) == {meta_a: ["mocosim.m.x_f__mutmut_3",
                                                                              "mocosim.m.x_g__mutmut_1"]}
    assert rs._survivors(tmp_path, "*", only=only) == {meta_a: ["mocosim.m.x_g__mutmut_1"]}
    # the command line: its switches, anywhere, and --pattern's value; then the selection they make
    opts = rs._options(["validation", "--open-in-record", "tests/a.py", "--pattern", "*x_f*", "tests/b.py::t",
                        "--unchecked"])
    assert opts == {"area": "validation", "tests": ["tests/a.py", "tests/b.py::t"], "pattern": "*x_f*",
                    "dry_run": False, "unchecked": True, "open_in_record": True}
    assert rs._selection(tmp_path, record, opts) == {meta_a: ["mocosim.m.x_f__mutmut_3"]}
    assert rs._selection(tmp_path, record, {**opts, "open_in_record": False}) == {
        meta_a: ["mocosim.m.x_f__mutmut_1", "mocosim.m.x_f__mutmut_3"]}
    plain = rs._options(["validation", "tests/a.py", "--dry-run"])
    assert plain == {"area": "validation", "tests": ["tests/a.py"], "pattern": "*", "dry_run": True,
                     "unchecked": False, "open_in_record": False}
    assert rs._selection(tmp_path, record, plain) == {meta_a: ["mocosim.m.x_f__mutmut_1", "mocosim.m.x_g__mutmut_1"]}
    assert rs._options(["validation"]) is None and rs._options(["--unchecked", "validation"]) is None


def test_rechecks_of_one_module_side_by_side_keep_each_others_kills(tmp_path):
    """Each kill is written by re-reading the .meta under its lock: two rechecks of the same module (two
    processes, each killing its own mutants) leave every kill recorded, and the other keys as they were."""
    import multiprocessing

    sys.path.insert(0, str(ROOT / "scripts"))
    rs = _module(ROOT / "scripts" / "recheck_survivors.py")
    meta = tmp_path / "x.py.meta"
    names = [f"m.x_f__mutmut_{i}" for i in range(40)]
    meta.write_text(json.dumps({"exit_code_by_key": {**dict.fromkeys(names), "m.x_g__mutmut_1": 0},
                                "durations": {"m.x_f__mutmut_1": 1.5}}))
    ctx = multiprocessing.get_context("fork")
    procs = [ctx.Process(target=lambda part=part: [rs._record_kill(meta, n) for n in part]) for part in
             (names[0::2], names[1::2])]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
        assert p.exitcode == 0
    data = json.loads(meta.read_text())
    assert data["exit_code_by_key"] == {**dict.fromkeys(names, 1), "m.x_g__mutmut_1": 0}
    assert data["durations"] == {"m.x_f__mutmut_1": 1.5} and not meta.with_name("x.py.meta.tmp").exists()
    # one kill in this process: that mutant alone marked 1, the file replaced whole (no temporary left)
    one = tmp_path / "y.py.meta"
    one.write_text(json.dumps({"exit_code_by_key": {"m.y__mutmut_1": None, "m.y__mutmut_2": 0}, "durations": {}}))
    rs._record_kill(one, "m.y__mutmut_2")
    assert json.loads(one.read_text()) == {"exit_code_by_key": {"m.y__mutmut_1": None, "m.y__mutmut_2": 1},
                                           "durations": {}}
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("y.")) == ["y.py.meta", "y.py.meta.lock"]


def test_validate_memory_measures_each_log_in_its_own_process_and_writes_the_ratio(tmp_path, cache, monkeypatch,
                                                                                   capsys):
    """A 10 s and a 20 s log: each figure in the record, the ratio of the two peaks, the line it prints."""
    vm = _module(ROOT / "benchmarks" / "validate_memory.py")
    monkeypatch.setenv("MOCOSIM_CACHE", str(cache))
    out = tmp_path / "vm.json"
    assert vm.main(["--short", "10", "--long", "20", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    short, long = r["short"], r["long"]
    assert (short["simulated_s"], long["simulated_s"]) == (10.0, 20.0)
    assert 0 < short["log_MB"] < long["log_MB"] < 10 and short["validate_s"] > 0 and long["validate_s"] > 0
    assert abs(long["validate_s_per_simulated_s"] - long["validate_s"] / 20) <= 0.005 / 20 + 1e-4  # (rounded apart)
    # above the process, not beside it (how much above depends on what the imports left: 0 on some machines)
    assert 0 <= short["peak_above_start_MB"] < 300 and 0 <= long["peak_above_start_MB"] < 300
    assert r["memory_ratio"] == round(long["peak_above_start_MB"] / max(short["peak_above_start_MB"], 1e-9), 2)
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line == (f"validation: a 10 s log {short['peak_above_start_MB']} MB above the process, "
                    f"{short['validate_s_per_simulated_s']} s per simulated s; a 20 s log {long['peak_above_start_MB']} "
                    f"MB, {long['validate_s_per_simulated_s']} s per simulated s: {r['memory_ratio']:.1f} x the memory "
                    "(target 1.2)")


def _toy_area(root: Path, test_body: str) -> Path:
    """A repository of one mutation area, `toy`: scripts/ (recheck_survivors.py and layout.py, copied),
    pyproject.toml, a test file, and the area's mutants folder, whose mocosim.m.f reads the mutant under
    test as mutmut's trampoline does (mutant 1: x - 1; 2: x + 1 written otherwise, equivalent; 3: x + 2,
    not run yet). Its .meta: 1 and 2 survived, 3 not checked."""
    import shutil

    (root / "scripts").mkdir(parents=True)
    for s in ("recheck_survivors.py", "layout.py"):
        shutil.copy2(ROOT / "scripts" / s, root / "scripts" / s)
    (root / "pyproject.toml").write_text('[[tool.mocosim.mutation]]\narea = "toy"\nmodules = ["m.py"]\n'
                                         'tests = ["tests/test_m.py"]\n')
    (root / "tests").mkdir()
    (root / "tests" / "test_m.py").write_text("from mocosim.m import f\n\n\ndef test_f():\n" + test_body)
    pkg = root / "build" / "mutation" / "toy" / "mutants" / "mocosim"
    pkg.mkdir(parents=True)
    (pkg.parent / "tests").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "m.py").write_text(
        "from mutmut.mutation.trampoline import get_mutant_under_test\n\n\ndef f(x):\n"
        "    m = get_mutant_under_test()\n"
        "    return {'mocosim.m.x_f__mutmut_1': x - 1, 'mocosim.m.x_f__mutmut_2': 1 + x,\n"
        "            'mocosim.m.x_f__mutmut_3': x + 2}.get(m, x + 1)\n")
    meta = pkg / "m.py.meta"
    meta.write_text(json.dumps({"exit_code_by_key": {"mocosim.m.x_f__mutmut_1": 0, "mocosim.m.x_f__mutmut_2": 0,
                                                     "mocosim.m.x_f__mutmut_3": None}}))
    return meta


def _recheck(root: Path, *args: str):
    import subprocess

    return subprocess.run([sys.executable, str(root / "scripts" / "recheck_survivors.py"), *args], cwd=root,
                          capture_output=True, text=True, timeout=300)


def test_recheck_runs_each_mutant_switched_on_and_records_the_ones_its_tests_kill(tmp_path):
    """The whole command on a toy area: the tests copied into the mutants' folder, a clean session first,
    each selected mutant run in a forked pytest with it switched on; a kill is exit code 1 in the .meta,
    a survivor keeps 0, a mutant not run yet stays not checked unless --unchecked; --dry-run writes nothing."""
    meta = _toy_area(tmp_path, "    assert f(1) == 2\n")
    codes = lambda: json.loads(meta.read_text())["exit_code_by_key"]  # noqa: E731
    dry = _recheck(tmp_path, "toy", "tests/test_m.py", "--dry-run", "--unchecked")
    assert dry.returncode == 0, dry.stderr
    assert "killed   mocosim.m.x_f__mutmut_1" in dry.stdout and "2 killed, 1 still surviving" in dry.stdout
    assert codes()["mocosim.m.x_f__mutmut_1"] == 0  # (dry: nothing written)
    assert (meta.parent.parent / "tests" / "test_m.py").is_file()  # the test, copied where the mutants' tests are
    done = _recheck(tmp_path, "toy", "tests/test_m.py")
    assert done.returncode == 0, done.stderr
    assert "survived mocosim.m.x_f__mutmut_2" in done.stdout and "1 killed, 1 still surviving" in done.stdout
    assert codes() == {"mocosim.m.x_f__mutmut_1": 1, "mocosim.m.x_f__mutmut_2": 0, "mocosim.m.x_f__mutmut_3": None}
    _recheck(tmp_path, "toy", "tests/test_m.py", "--unchecked", "--pattern", "*mutmut_3")
    assert codes()["mocosim.m.x_f__mutmut_3"] == 1


def test_recheck_records_nothing_where_the_tests_fail_on_the_code_as_it_is(tmp_path):
    meta = _toy_area(tmp_path, "    assert f(1) == 3\n")  # fails with no mutant switched on (and kills all)
    got = _recheck(tmp_path, "toy", "tests/test_m.py", "--unchecked")
    assert got.returncode == 1 and "the tests fail on the code as it is: nothing recorded" in got.stderr
    assert set(json.loads(meta.read_text())["exit_code_by_key"].values()) == {0, None}
    unknown = _recheck(tmp_path, "nope", "tests/test_m.py")
    assert unknown.returncode == 2 and "unknown mutation area 'nope' (areas: toy)" in unknown.stderr
    usage = _recheck(tmp_path, "toy")
    assert usage.returncode == 2 and "recheck_survivors.py AREA TEST" in usage.stderr
