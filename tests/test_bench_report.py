"""The figures pages written from records: the README's speed table (benchmarks/update_readme.py)
and the named mutations' table (scripts/mutation_report.py), as GitHub renders them."""
import importlib.util
import json
from pathlib import Path

from test_validate import check_gfm_tables

ROOT = Path(__file__).resolve().parent.parent


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_speed_table_quotes_each_figure_and_the_machines_own_scaling(tmp_path, monkeypatch):
    """Five rows of three cells from one closed_loop.json, each figure as measured; the gate's row
    names this machine's own two-process ratio when the run measured it, and only then."""
    mod = _module(ROOT / "benchmarks" / "update_readme.py")
    (tmp_path / "benchmarks").mkdir()
    record = {"machine": "x86_64, 2 cores", "dask_runs": 200, "dask_workers": 2, "dask_runs_per_s": 10.71,
              "machine_j2_over_j1": 0.528,
              "ratios": {"mocosim run / drake process (whole process, 10 s)": 0.7604, "reference_recorded / drake": 3.4201,
                         "FMU loop per-step cost / bare C++ loop (reference_recorded)": 1.707,
                         "gate -j 2 / -j 1": 0.515}}
    monkeypatch.setattr(mod, "ROOT", tmp_path)
    for machine in (0.528, None):
        record["machine_j2_over_j1"] = machine
        (tmp_path / "benchmarks" / "closed_loop.json").write_text(json.dumps(record))
        text = mod.speed()
        check_gfm_tables(text, columns=3)
        rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "figure" not in ln]
        assert [r.split(" | ")[1] for r in rows] == [
            "0.76 x Drake's wall time", "3.42 x Drake's steps/s", "1.71 x",
            "0.52 x the wall time" + (" (two independent CPU-bound processes on this machine: 0.53 x)" if machine else ""),
            "10.7 runs/s"]
    # with every figure a full make bench records (the slopes of a run and one twice as long, the validated
    # process, the latency sweep): every cell of every row, and the lines above the table
    record.update({"mocosim_run_validated_s": 2.153, "drake_process_s": 0.981, "machine_j2_over_j1": 0.528,
                   "dask_runs": 150, "dask_workers": 3})
    record["ratios"].update({"FMU loop per-step slope / bare C++ loop (reference_recorded)": 1.0704,
                             "start-up of a run [ms] (reference_recorded)": 15.9,
                             "recording's per-step slope over the unrecorded loop's": 0.0194})
    (tmp_path / "benchmarks" / "closed_loop.json").write_text(json.dumps(record))
    (tmp_path / "benchmarks" / "sweep_rate.json").write_text(json.dumps(
        {"runs": 20, "duration_s": 1.0, "sweep_runs_per_s": 2.0, "limit_runs_per_s": 16.43, "ratio": 0.1217,
         "validate_s": 0.1312, "latency": {"ratio": 0.2249}}))
    text = mod.speed()
    check_gfm_tables(text, columns=3)
    assert text.splitlines() == [
        "Measured by `make bench` (`benchmarks/closed_loop.py` and the scripts named) on x86_64, 2 cores; each is a "
        "ratio of two runs made side by side, or a count (absolute times drift on a shared machine):", "",
        "| figure | measured | target |", "|---|---|---|",
        "| `mocosim run scenarios/panda_computed_torque.yaml --set duration=10s --no-validate`, the whole process, "
        "against `benchmarks/drake_loop.py` as a process (the same loop in Drake) | 0.76 x Drake's wall time (with the "
        "validation `run` does by default: 2.2 s against 1.0 s) | at most 0.8 |",
        "| the recorded reference loop (native FMUs, one RK4 step per period, MCAP), in-process | 3.42 x Drake's "
        "steps/s | at least 1.5 |",
        "| the recorded reference loop's cost per step against the bare C++ loop of the same maths "
        "(`benchmarks/bare_loop.cpp`, which times its loop alone): the slope between a run and one twice as long | "
        "1.07 x (the whole run, its start-up of 16 ms in: 1.71 x) | at most 1.25 |",
        "| recording's cost per step over the unrecorded loop's (the same slopes; the log's writes on a thread of "
        "their own) | 1.9% | at most 15 % |",
        "| `mocosim gate scenarios/suite.yaml -j 2` against `-j 1` | 0.52 x the wall time (two independent CPU-bound "
        "processes on this machine: 0.53 x) | at most 0.5 |",
        "| a sweep of 150 short runs on a Dask cluster (`dask scheduler` + 3 `dask worker`s, "
        "`benchmarks/dask_sweep.py`) | 10.7 runs/s |  |",
        "| a sweep of 20 runs of 1 s on one core, recorded and validated (`benchmarks/sweep_rate.py`), against the "
        "same runs' loops back to back in one process | 0.12 of the limit (2.0 against 16.4 runs/s; a run validated "
        "in 0.13 s); a latency x noise seed sweep, whose runs share the ideal loop: 0.22 | at least 0.7 |"]
    del record["ratios"]["FMU loop per-step slope / bare C++ loop (reference_recorded)"], record["drake_process_s"]
    (tmp_path / "benchmarks" / "closed_loop.json").write_text(json.dumps(record))
    assert ("| the recorded reference loop's cost per step against the bare C++ loop of the same maths "
            "(`benchmarks/bare_loop.cpp`) | 1.71 x | at most 1.25 |") in mod.speed().splitlines()  # no slope: the run
    assert "0.76 x Drake's wall time | at most 0.8 |" in mod.speed()  # no Drake process: no validated figure beside
    del record["dask_runs"], record["dask_workers"]  # a record from before they were written: the sweep's own
    (tmp_path / "benchmarks" / "closed_loop.json").write_text(json.dumps(record))
    assert ("| a sweep of 200 short runs on a Dask cluster (`dask scheduler` + 2 `dask worker`s, "
            "`benchmarks/dask_sweep.py`) | 10.7 runs/s |  |") in mod.speed().splitlines()


def test_the_sweep_rows_quote_the_ratio_and_say_when_a_resumed_sweep_did_not_hold_every_run_once(tmp_path,
                                                                                                 monkeypatch):
    mod = _module(ROOT / "benchmarks" / "update_readme.py")
    (tmp_path / "benchmarks").mkdir()
    monkeypatch.setattr(mod, "ROOT", tmp_path)
    assert mod._scale_rows() == []  # no record: no row
    (tmp_path / "benchmarks" / "sweep_rate.json").write_text(json.dumps(
        {"runs": 20, "duration_s": 1.0, "sweep_runs_per_s": 2.0, "limit_runs_per_s": 16.43, "ratio": 0.1217,
         "validate_s": 0.1312}))
    (tmp_path / "benchmarks" / "validate_memory.json").write_text(json.dumps(
        {"short": {"simulated_s": 10.0, "peak_above_start_MB": 19.4, "validate_s_per_simulated_s": 0.08},
         "long": {"simulated_s": 600.0, "peak_above_start_MB": 1130.2, "validate_s_per_simulated_s": 0.1011},
         "memory_ratio": 58.26}))
    resume = {"runs": 10000, "duration_s": 0.2, "runs_per_s": 6.512, "in_store": 10000, "distinct_in_store": 10000,
              "finished_runs_run_again": 0}
    for again, verdict in ((0, "every run once in the store, no finished run run again"), (3, "NOT every run once")):
        (tmp_path / "benchmarks" / "dask_resume.json").write_text(json.dumps({**resume, "finished_runs_run_again": again}))
        rows = mod._scale_rows()
        check_gfm_tables("| figure | measured | target |\n|---|---|---|\n" + "\n".join(rows), columns=3)
        assert rows == [  # every cell: what was measured, how, and the target
            "| a sweep of 20 runs of 1 s on one core, recorded and validated (`benchmarks/sweep_rate.py`), against "
            "the same runs' loops back to back in one process | 0.12 of the limit (2.0 against 16.4 runs/s; a run "
            "validated in 0.13 s) | at least 0.7 |",
            "| validation's peak memory, a 600 s log against a 10 s one (`benchmarks/validate_memory.py`) | 58.3 x "
            "(1130 against 19 MB; 0.101 s per simulated s) | at most 1.2 |",
            "| a sweep of 10000 runs of 0.2 s on a Dask cluster (a scheduler, 2 workers) that loses a worker and its "
            f"client part way and is resumed (`benchmarks/dask_resume.py`) | 6.5 runs/s; {verdict} | every run once |"]


def test_the_named_mutations_table_has_a_row_of_three_cells_per_mutation():
    """docs/mutation.md's named mutations (pipes inside a bug, a mutation or a test id escaped): one
    row per mutation of benchmarks/named_mutations.json, three cells each, every one killed."""
    named = json.loads((ROOT / "benchmarks" / "named_mutations.json").read_text())
    md = (ROOT / "docs" / "mutation.md").read_text()
    start = md.index("## Named mutations")
    section = md[start:md.index("\n## ", start + 1)]
    check_gfm_tables(section, columns=3)
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and not ln.startswith("| bug ")]
    assert len(rows) == len(named) == 9 and all(r["killed"] for r in named.values())
    assert all(r["killed_by"].split("::")[0].replace("|", "\\|") in row for r, row in zip(named.values(), rows))


def test_the_equivalents_checked_by_hand_table_has_a_row_of_three_cells_per_mutant():
    """docs/mutation.md's sample of equivalents re-read by hand: a GFM table of mutant, verdict, why, one
    row per entry of benchmarks/mutation_equivalents_checked.json."""
    checked = json.loads((ROOT / "benchmarks" / "mutation_equivalents_checked.json").read_text())["checked"]
    md = (ROOT / "docs" / "mutation.md").read_text()
    start = md.index("## Equivalent mutants re-checked by hand")
    section = md[start:md.index("\n## ", start + 1)]
    check_gfm_tables(section, columns=3)
    rows = [ln for ln in section.splitlines() if ln.startswith("| `")]
    assert len(rows) == len(checked) and all(f"`{name}`" in row for name, row in zip(checked, rows))


def test_the_benchmarks_page_quotes_every_loop_and_every_sentence_from_its_record(tmp_path, monkeypatch):
    """docs/benchmarks.md's block (update_readme.figures): a row of three cells per loop with its ratio to
    Drake, then one sentence per figure the record holds, each number from its own key."""
    mod = _module(ROOT / "benchmarks" / "update_readme.py")
    (tmp_path / "benchmarks").mkdir()
    monkeypatch.setattr(mod, "ROOT", tmp_path)
    r = {"machine": "x86_64, 2 cores", "validated_log_s": 10.0, "validate_s": 0.523,
         "steps_per_s": {"reference_recorded": 90662.0, "reference_unrecorded": 97101.0, "native_recorded": 29152.0,
                         "python_recorded": 7094.0, "python_unrecorded": 8284.0, "in_process": 13465.0,
                         "drake": 26783.0},
         "ratios": {"reference_recorded / drake": 3.415, "recording overhead (reference)": 0.0749,
                    "recording overhead (python)": 0.1649,
                    "FMU loop per-step slope / bare C++ loop (reference_recorded)": 1.138,
                    "FMU loop per-step slope / bare C++ loop (reference_unrecorded)": 1.053,
                    "start-up of a run [ms] (reference_recorded)": 6.6,
                    "start-up of a run [ms] (reference_unrecorded)": 9.4},
         "max |q(1 RK4 step/ms) - q(4 substeps/ms)| [rad]": 1.81e-12, "cost_per_step_60s_over_10s": 0.935,
         "peak_rss_growth_MiB_for_60s_run": 2.0}
    (tmp_path / "benchmarks" / "closed_loop.json").write_text(json.dumps(r))
    (tmp_path / "benchmarks" / "batch_speedup.json").write_text(json.dumps(
        {"runs": 8, "j1_s": 7.2, "j2_s": 3.8, "speedup": 1.91, "cores": 2}))
    text = mod.figures()
    check_gfm_tables(text, columns=3)
    assert text.splitlines() == [
        "| loop | steps/s | ratio to Drake |", "|---|---|---|",
        "| **reference loop**: native FMUs, one RK4 step per 1 ms period, recorded to MCAP | 90662 | 3.39 |",
        "| the same, not recorded | 97101 | 3.63 |",
        "| native FMUs, the plant's default 4 RK4 substeps per period, recorded | 29152 | 1.09 |",
        "| Python FMUs (pythonfmu), one RK4 step per period, recorded | 7094 | 0.26 |",
        "| Python FMUs, not recorded | 8284 | 0.31 |",
        "| bare in-process loop of the same maths (pinocchio from Python, 1 RK4 step per period) | 13465 | 0.50 |",
        "| Drake: InverseDynamicsController, ZOH 1 kHz, discrete plant 1 ms (`benchmarks/drake_loop.py`) | 26783 | "
        "1.00 |", "",
        "The recorded reference loop runs at 3.42 times Drake's speed. Recording costs 7% on top of the unrecorded "
        "loop (16% for the slower Python FMUs). Per step, start-up apart (the slope between a run and one twice as "
        "long), the recorded loop costs 1.14 times the bare C++ loop and the unrecorded one 1.05 times; a run's "
        "start-up is 7 ms recorded, 9 ms not. One RK4 step per period changes q by at most 1.8e-12 rad against 4 "
        "substeps here. Validating the 10 s log takes 0.52 s. A 60 s run costs 0.94 times the per-step time of a "
        "10 s run and grows the peak memory by 2 MiB. Batch of 8 runs: -j 1 7.2 s, -j 2 3.8 s, a 1.91x speed-up on "
        "2 cores.",
        "Machine: x86_64, 2 cores. Command: `make bench` (`python benchmarks/closed_loop.py`)."]
    del r["steps_per_s"]["drake"], r["ratios"]["reference_recorded / drake"]  # no Drake: no ratio column
    (tmp_path / "benchmarks" / "closed_loop.json").write_text(json.dumps(r))
    text = mod.figures()
    check_gfm_tables(text, columns=2)
    assert text.splitlines()[:3] == ["| loop | steps/s |", "|---|---|", "| **reference loop**: native FMUs, one RK4 "
                                     "step per 1 ms period, recorded to MCAP | 90662 |"]
    assert text.splitlines()[-2].startswith("Recording costs 7% on top")  # (no sentence on Drake)
