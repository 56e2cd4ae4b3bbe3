"""scripts/mutate.py's care for mutmut's own copies: a copy a run cut short left empty or half written is
removed (mutmut writes it again), a good one is kept; a run that measured nothing leaves the record alone."""
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import mutate  # noqa: E402


def _area(tmp_path, copies):
    for rel, text in copies.items():
        for where in (tmp_path / rel, tmp_path / "mutants" / rel):
            where.parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("def f(x):\n    return x + 1\n")
        (tmp_path / "mutants" / rel).write_text(text)
    return tmp_path


def test_a_copy_cut_short_is_removed_and_a_good_one_kept(tmp_path):
    dest = _area(tmp_path, {"mocosim/pipeline/a.py": "", "mocosim/pipeline/b.py": "def f(x):\n    return x +",
                            "mocosim/pipeline/c.py": "def f(x):\n    return x + 2\n"})
    removed = mutate.repair(dest, ["pipeline/a.py", "pipeline/b.py", "pipeline/c.py", "pipeline/missing.py"])
    assert sorted(p.name for p in removed) == ["a.py", "b.py"]
    assert not (dest / "mutants/mocosim/pipeline/a.py").exists() and (dest / "mutants/mocosim/pipeline/c.py").is_file()
    (dest / "mocosim/pipeline/e.py").write_text("")  # an empty module (an __init__) may have an empty copy
    (dest / "mutants/mocosim/pipeline/e.py").write_text("")
    assert mutate.repair(dest, ["pipeline/e.py"]) == []


def test_a_run_is_measured_only_when_mutmut_wrote_a_verdict(tmp_path):
    meta = tmp_path / "mutants" / "mocosim" / "x.py.meta"
    meta.parent.mkdir(parents=True)
    meta.write_text("{}")
    began = time.time() + 5
    assert not mutate._measured_since(tmp_path, began)
    assert mutate._measured_since(tmp_path, began - 60)


def test_the_equivalents_checked_by_hand_are_mutants_of_the_records():
    """Each mutant of the hand-checked sample is in the mutation records and, where it still survives, still
    classified equivalent by a rule (a confirmed one) - the sample's page section says what it says of them."""
    import json

    import mutation_report as R

    checked = json.loads((ROOT / "benchmarks" / "mutation_equivalents_checked.json").read_text())["checked"]
    results = R.verdicts([R.load(p) for p in sorted((ROOT / "benchmarks" / "mutation").glob("*.json"))])
    assert len(checked) >= 20
    for name, (verdict, why) in checked.items():
        assert name in results, name
        status, diff = results[name]
        plus = "\n".join(ln for ln in diff.splitlines() if ln.startswith("+"))
        if status in ("survived", "no tests"):
            assert any(rx.search(plus) for rx, _ in R.EQUIVALENT) == (verdict == "equivalent"), name
        assert why


def test_each_equivalence_rule_is_written_once():
    """The first rule that matches a mutant gives its reason: a second rule with the same pattern is never
    read (and its reason, if it differs, never shown)."""
    import mutation_report as R

    patterns = [rx.pattern for rx, _ in R.EQUIVALENT]
    assert len(patterns) == len(set(patterns)), sorted(p for p in set(patterns) if patterns.count(p) > 1)


def _rec(commit, status, hashes=None, diff=None):
    out = {"commit": commit, "status": status, "diff": diff or {}}
    if hashes is not None:
        out["hash"] = hashes
    return out


def test_an_old_verdict_stays_only_where_its_functions_code_is_the_same():
    """A partial run (g's mutant 1 checked) over a record: f's and h's verdicts are of the code with the same
    hash and stay; g's code changed (its mutant 2 now names another mutation): its old verdicts and diff go."""
    import mutation_report as R

    old = _rec("c1", {"m.x_f__mutmut_1": "killed", "m.x_g__mutmut_1": "killed", "m.x_g__mutmut_2": "survived",
                      "m.x_h__mutmut_1": "survived"},
               {"m.x_f": "aa", "m.x_g": "bb", "m.x_h": "cc"}, {"m.x_g__mutmut_2": "+ g2", "m.x_h__mutmut_1": "+ h1"})
    new = _rec("c2", {"m.x_f__mutmut_1": "not checked", "m.x_g__mutmut_1": "killed", "m.x_g__mutmut_2": "not checked",
                      "m.x_h__mutmut_1": "not checked"},
               {"m.x_f": "aa", "m.x_g": "BB", "m.x_h": "cc"})
    got = R.merged(old, new)
    assert got["status"] == {"m.x_f__mutmut_1": "killed", "m.x_g__mutmut_1": "killed",
                             "m.x_g__mutmut_2": "not checked", "m.x_h__mutmut_1": "survived"}
    assert got["diff"] == {"m.x_h__mutmut_1": "+ h1"}
    assert got["hash"] == {"m.x_f": "aa", "m.x_g": "BB", "m.x_h": "cc"}
    assert got["commit"] == "c1 c2"
    # every old verdict of other code: only the new commit is named
    only_new = R.merged(_rec("c1", {"m.x_g__mutmut_2": "survived"}, {"m.x_g": "bb"}),
                        _rec("c2", {"m.x_g__mutmut_2": "not checked"}, {"m.x_g": "BB"}))
    assert only_new["status"] == {"m.x_g__mutmut_2": "not checked"} and only_new["commit"] == "c2"
    # a run that judged nothing (a pattern matching no mutant): the record's commits stay as they were
    idle = R.merged(old, _rec("c3", dict.fromkeys(old["status"], "not checked"), {"m.x_f": "aa", "m.x_g": "bb",
                                                                                   "m.x_h": "cc"}))
    assert idle["commit"] == "c1" and idle["status"] == old["status"]


def _page(tmp_path, rec) -> str:
    """docs/mutation.md as scripts/mutation_report.py writes it from one record."""
    import json
    import subprocess

    path = tmp_path / "area.json"
    path.write_text(json.dumps(rec))
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "mutation_report.py"), str(path)],
                          capture_output=True, text=True, check=True).stdout


def test_a_verdict_recorded_before_hashes_stays_and_leaves_its_function_without_one(tmp_path):
    """A record without hashes (of unknown code): its verdicts stay, and their function gets no hash until
    every verdict of it is of the new run's code; then the report counts them as of known code."""
    import mutation_report as R

    old = _rec("c1", {"m.x_f__mutmut_1": "killed", "m.x_f__mutmut_2": "killed", "m.x_gone__mutmut_1": "killed"})
    partial = R.merged(old, _rec("c2", {"m.x_f__mutmut_1": "killed", "m.x_f__mutmut_2": "not checked"}, {"m.x_f": "aa"}))
    assert partial["status"] == {"m.x_f__mutmut_1": "killed", "m.x_f__mutmut_2": "killed"}  # x_gone: code removed
    assert partial["hash"] == {}
    page = _page(tmp_path, partial)
    assert "| `m` | 2 | 2 | 0 | 0 | 0 | 0 | 100.0% | 2 |" in page.splitlines()
    assert "\n0 of the 2 checked verdicts are of code the records name by mutmut's hash" in page
    whole = R.merged(partial, _rec("c3", {"m.x_f__mutmut_1": "killed", "m.x_f__mutmut_2": "survived"}, {"m.x_f": "aa"},
                                   {"m.x_f__mutmut_2": "+ f2"}))
    assert whole["hash"] == {"m.x_f": "aa"} and whole["diff"] == {"m.x_f__mutmut_2": "+ f2"}
    assert whole["commit"] == "c3"
    page = _page(tmp_path, whole)
    assert "| `m` | 2 | 1 | 0 | 1 | 0 | 0 | 50.0% | 0 |" in page.splitlines() and "checked verdicts are" not in page


def test_an_unread_modules_verdicts_and_hashes_stay(tmp_path):
    """A module whose .meta a run could not read keeps its old verdicts and hashes; record() reads the
    hashes of the others from mutmut's .meta (hash_by_function_name)."""
    import json

    import mutation_report as R

    where = tmp_path / "mutants" / "mocosim" / "pipeline"
    where.mkdir(parents=True)
    (where / "a.py.meta").write_text(json.dumps({"exit_code_by_key": {"mocosim.pipeline.a.x_f__mutmut_1": 1},
                                                 "hash_by_function_name": {"x_f": "aa"}}))
    (where / "b.py.meta").write_text("{not json")
    (tmp_path / "COMMIT").write_text("c2\n")
    new = R.record(tmp_path)
    assert new["hash"] == {"pipeline.a.x_f": "aa"} and new["unread"] == ["pipeline.b"]
    old = _rec("c1", {"pipeline.a.x_f__mutmut_1": "survived", "pipeline.b.x_g__mutmut_1": "killed"},
               {"pipeline.a.x_f": "zz", "pipeline.b.x_g": "bb"})
    got = R.merged(old, new)
    assert got["status"] == {"pipeline.a.x_f__mutmut_1": "killed", "pipeline.b.x_g__mutmut_1": "killed"}
    assert got["hash"] == {"pipeline.a.x_f": "aa", "pipeline.b.x_g": "bb"} and got["commit"] == "c1 c2"


def test_a_function_gets_a_hash_only_where_git_shows_one_code_through_the_records_runs(tmp_path, monkeypatch):
    """scripts/mutation_hashes.py on a repository of three commits: f is the same at the record's commit,
    at the later commit that changed the module and at HEAD (it gets the copy's hash); g changed after the
    record's run (its verdicts may name an earlier g's mutants: no hash); k is the same at the record's commit
    and at HEAD but not in between (it may have been mutated as that: no hash); h is new since (no verdict)."""
    import json
    import subprocess

    import mutation_hashes as H

    repo = tmp_path / "repo"
    (repo / "pipeline").mkdir(parents=True)
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git[:3], "init", "-q"], check=True)

    def commit(text):
        (repo / "pipeline" / "m.py").write_text(text)
        subprocess.run([*git, "add", "-A"], check=True)
        subprocess.run([*git, "commit", "-qm", "c"], check=True)
        return subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()

    f = "def f(x):\n    return x + 1\n"
    k = "\n\ndef k(x):\n    return {}\n"
    first = commit(f + "\n\ndef g(x):\n    return x\n" + k.format("x"))
    commit(f + "\n\ndef g(x):\n    return -x\n" + k.format("2 * x"))
    commit(f + "\n\ndef g(x):\n    return -x\n\n\ndef h(x):\n    return x\n" + k.format("x"))
    copy = tmp_path / "copy"
    (copy / "mocosim" / "pipeline").mkdir(parents=True)
    (copy / "mocosim" / "pipeline" / "m.py").write_text((repo / "pipeline" / "m.py").read_text())
    (copy / "mutants" / "mocosim" / "pipeline").mkdir(parents=True)
    (copy / "mutants" / "mocosim" / "pipeline" / "m.py.meta").write_text(json.dumps(
        {"exit_code_by_key": {}, "hash_by_function_name": {"x_f": "ff", "x_g": "gg", "x_h": "hh", "x_k": "kk"}}))
    record = tmp_path / "rec.json"
    record.write_text(json.dumps({"commit": f"{first}+changes", "diff": {}, "status": {
        "pipeline.m.x_f__mutmut_1": "killed", "pipeline.m.x_g__mutmut_1": "killed",
        "pipeline.m.x_h__mutmut_1": "not checked", "pipeline.m.x_k__mutmut_1": "killed"}}))
    monkeypatch.setattr(H, "__file__", str(repo / "scripts" / "mutation_hashes.py"))
    assert H.main([str(copy), str(record), "--dry-run"]) == 0 and "hash" not in json.loads(record.read_text())
    assert H.main([str(copy), str(record)]) == 0
    assert json.loads(record.read_text())["hash"] == {"pipeline.m.x_f": "ff"}
    # the copy's f differs from HEAD's: its hash is not HEAD's code, none is given
    (copy / "mocosim" / "pipeline" / "m.py").write_text("def f(x):\n    return x + 2\n")
    record.write_text(json.dumps({**json.loads(record.read_text()), "hash": {}}))
    H.main([str(copy), str(record)])
    assert json.loads(record.read_text())["hash"] == {}
    assert H.main([str(copy)]) == 2


def test_a_verdict_is_of_the_code_its_run_measured_as_the_records_history_says(tmp_path, monkeypatch):
    """A record committed twice: its first version (run at c1) judged f and g; g changed at c2 and was run
    again at c3 (its verdict changed, and the version named c3). g's verdict is of c3's code, which HEAD
    still has: it gets its hash, though g differs at c1, a commit the record names; f's verdict is still
    c1's and f changed since: none."""
    import json
    import subprocess

    import mutation_hashes as H

    repo = tmp_path / "repo"
    (repo / "pipeline").mkdir(parents=True)
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git[:3], "init", "-q"], check=True)
    record = repo / "rec.json"

    def commit(code, rec=None):
        (repo / "pipeline" / "m.py").write_text(code)
        if rec is not None:
            record.write_text(json.dumps(rec))
        subprocess.run([*git, "add", "-A"], check=True)
        subprocess.run([*git, "commit", "-qm", "c"], check=True)
        return subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()

    def code(f_body, g_body):
        return f"def f(x):\n    return {f_body}\n\n\ndef g(x):\n    return {g_body}\n"

    c1 = commit(code("x", "x"))
    commit(code("x", "-x"), {"commit": c1, "diff": {}, "status": {"pipeline.m.x_f__mutmut_1": "killed",
                                                                    "pipeline.m.x_g__mutmut_1": "survived"}})
    c3 = commit(code("2 * x", "-x"))
    commit(code("2 * x", "-x"), {"commit": f"{c1} {c3}", "diff": {}, "status": {"pipeline.m.x_f__mutmut_1": "killed",
                                                                                  "pipeline.m.x_g__mutmut_1": "killed"}})
    rec = json.loads(record.read_text())
    assert H.measured_at(repo, record, rec) == {"pipeline.m.x_f__mutmut_1": [c1], "pipeline.m.x_g__mutmut_1": [c3]}
    copy = tmp_path / "copy"
    (copy / "mocosim" / "pipeline").mkdir(parents=True)
    (copy / "mocosim" / "pipeline" / "m.py").write_text(code("2 * x", "-x"))
    (copy / "mutants" / "mocosim" / "pipeline").mkdir(parents=True)
    (copy / "mutants" / "mocosim" / "pipeline" / "m.py.meta").write_text(json.dumps(
        {"exit_code_by_key": {}, "hash_by_function_name": {"x_f": "ff", "x_g": "gg"}}))
    monkeypatch.setattr(H, "__file__", str(repo / "scripts" / "mutation_hashes.py"))
    assert H.main([str(copy), str(record)]) == 0
    assert json.loads(record.read_text())["hash"] == {"pipeline.m.x_g": "gg"}
