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
