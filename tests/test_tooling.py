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
