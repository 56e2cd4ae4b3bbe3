"""A batch's results store (pipeline/batch/store.py): rows that read back as the summaries they were
made of, through Parquet and a second reader (DuckDB's SQL would do; pyarrow's dataset reader, which
knows nothing of our layout, is used); a batch stopped before its rows were written resumes without
running a finished run again, each run once in the store; `record: metrics` and `failing` keep the
logs they say; a store folder that is a symlink, or a part that is not Parquet, is refused (exit 2)."""
from __future__ import annotations

import math
from pathlib import Path

import pyarrow.dataset as ds
import pytest
import yaml
from click.testing import CliRunner

from mocosim.pipeline.batch import batch as B
from mocosim.pipeline.batch.batch import run_batch
from mocosim.pipeline.batch.store import FOLDER, ResultStore, flatten, unflatten
from mocosim.pipeline.cli import main
from mocosim.pipeline.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
PD = str(ROOT / "scenarios" / "panda_pd_gravity_tuned.yaml")
SMALL = {"base": PD, "set": {"duration": 0.1, "checks": {"converges": False}},
         "sweep": {"grid": {"latency.actuator": ["0ms", "4.5ms"], "controller.omega": [10, 20]}}}


def _summary(i: int, **swept) -> dict:
    return {"id": f"r{i}", "base": "b.yaml", "swept": swept, "status": "completed" if i % 3 else "ended_early",
            "passed": bool(i % 2), "checks": {"bounded": "pass", "converges": "fail" if i % 2 == 0 else "skip"},
            "margins": {"bounded": 0.25 * i, "converges": None},
            "why": {"converges": f"|e| = {i} rad"} if i % 2 == 0 else {}, "first": {"converges": 0.5} if i % 2 == 0 else {},
            "metrics": {"max_error_after_half": 1e-3 * i, "rms_torque": 2.0}, "reason": "" if i % 3 else "diverged",
            "wall_s": 0.1 * i, "log_kept": i % 2 == 0}


SUMMARIES = [_summary(0, **{"latency.actuator": "0ms", "controller.omega": 10, "plant.q0": [0.1, 0.2], "flag": True}),
             _summary(1, **{"latency.actuator": "4.5ms", "controller.omega": 12.5, "plant.q0": [0.3, 0.4], "flag": False}),
             _summary(2, **{"latency.actuator": "1ms", "controller.omega": 20, "plant.q0": [0.0, 0.0], "flag": True})]


def _normal(s: dict) -> dict:
    """A summary with its omega a float (a key of ints and floats reads back as floats)."""
    return {**s, "swept": {k: float(v) if k == "controller.omega" else v for k, v in s["swept"].items()}}


def test_rows_read_back_as_the_summaries_they_were_made_of(tmp_path):
    store = ResultStore(tmp_path)
    for s in SUMMARIES:
        store.add(s)
    store.flush()
    back = ResultStore(tmp_path).summaries()
    assert back == {s["id"]: _normal(s) for s in SUMMARIES}
    assert unflatten(flatten(SUMMARIES[0])) == SUMMARIES[0]


def test_a_reader_that_knows_nothing_of_mocosim_reads_the_columns(tmp_path):
    store = ResultStore(tmp_path)
    for s in SUMMARIES:
        store.add(s)
    store.flush()
    t = ds.dataset(str(tmp_path / FOLDER), format="parquet").to_table()
    rows = {r["id"]: r for r in t.to_pylist()}
    assert t.num_rows == 3 and rows["r1"]["controller.omega" if False else "swept.controller.omega"] == 12.5
    assert rows["r2"]["check.converges"] == "fail" and rows["r2"]["why.converges"] == "|e| = 2 rad"
    assert rows["r1"]["margin.converges"] is None and rows["r2"]["margin.bounded"] == 0.5
    assert rows["r0"]["swept.plant.q0"] == "[0.1, 0.2]"  # a list: its JSON text (field metadata json=1)
    assert t.schema.field("swept.plant.q0").metadata == {b"json": b"1"}
    assert t.schema.field("swept.flag").type == "bool" and t.schema.field("metric.rms_torque").type == "double"


def test_a_part_is_written_whole_or_not_at_all_and_the_latest_row_of_a_run_wins(tmp_path):
    store = ResultStore(tmp_path)
    store.add(SUMMARIES[0])
    store.flush()
    (tmp_path / FOLDER / "part-000001.parquet.tmp").write_bytes(b"PAR1 half written")  # a crash mid-write
    again = {**SUMMARIES[0], "status": "completed", "metrics": {"rms_torque": 3.0}}
    store.add(again)
    store.flush()
    assert [p.name for p in store.parts()] == ["part-000000.parquet", "part-000001.parquet"]
    assert store.summaries()["r0"]["metrics"] == {"rms_torque": 3.0}
    assert len(store.rows()) == 2
    store.compact()
    assert len(store.parts()) == 1 and len(store.rows()) == 1 and store.summaries()["r0"] == unflatten(flatten(again))


def test_rows_reach_the_disk_within_a_second_of_their_run(tmp_path, monkeypatch):
    from mocosim.pipeline.batch import store as S

    clock = [100.0]
    monkeypatch.setattr(S.time, "monotonic", lambda: clock[0])
    store = ResultStore(tmp_path)
    store.add(SUMMARIES[0])
    assert store.parts() == []  # within the second: kept
    clock[0] += S.FLUSH_S - 1e-6
    store.add(SUMMARIES[1])
    assert store.parts() == []
    clock[0] += 2e-6
    store.add(SUMMARIES[2])  # a second since the last write: the three written
    assert len(store.parts()) == 1 and len(store.rows()) == 3
    monkeypatch.setattr(S, "FLUSH_ROWS", 2)
    store.add(SUMMARIES[0])
    assert len(store.parts()) == 1
    store.add(SUMMARIES[1])  # two rows: written at once
    assert len(store.parts()) == 2


def test_a_batch_stopped_before_its_rows_were_stored_resumes_without_running_a_finished_run(tmp_path, cache,
                                                                                            monkeypatch):
    p = tmp_path / "b.yaml"
    p.write_text(yaml.safe_dump(SMALL))
    out = tmp_path / "out"
    _, jobs, first = run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)
    assert len(first) == 4 and all(s["status"] == "completed" for s in first)
    for part in ResultStore(out).parts():  # the client died before writing its rows: only the runs' summaries
        part.unlink()
    (out / f"{jobs[1].id}.json").unlink()  # and one run's summary lost too: that run alone runs again
    ran = []
    real = B.run_local

    def spy(todo, *a, **k):
        ran.extend(j.id for j in todo)
        return real(todo, *a, **k)

    monkeypatch.setattr(B, "run_local", spy)
    _, _, again = run_batch(p, out, n_jobs=1, cache_dir=cache, quiet=True)
    assert ran == [jobs[1].id]
    ids = [r["id"] for r in ResultStore(out).rows()]
    assert sorted(ids) == sorted(j.id for j in jobs)  # each run once
    def timeless(s):  # a run's wall time differs from one run to the next
        return {**{k: v for k, v in s.items() if k != "wall_s"},
                "metrics": {k: v for k, v in s["metrics"].items() if k != "wall_s"}}

    assert [timeless(s) for s in again] == [timeless(s) for s in first]
    run_batch(p, out, n_jobs=1, force=True, cache_dir=cache, quiet=True)  # --force: every run again, once
    assert sorted(r["id"] for r in ResultStore(out).rows()) == sorted(j.id for j in jobs)


@pytest.mark.parametrize("record", ["metrics", "failing"])
def test_record_metrics_keeps_no_log_and_failing_keeps_the_failing_runs_logs(tmp_path, cache, monkeypatch, record):
    doc = {**SMALL, "record": record}
    p = tmp_path / "b.yaml"
    p.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    _, jobs, summaries = run_batch(p, out, n_jobs=2, cache_dir=cache, quiet=True)
    passed = {s["id"]: s["passed"] for s in summaries}
    assert set(passed.values()) == {True, False}  # 4.5 ms of latency breaks this PD loop's claims
    logs = {f.name.removesuffix(".mcap") for f in out.glob("*.mcap")}
    assert logs == (set() if record == "metrics" else {i for i, ok in passed.items() if not ok})
    assert not list(out.glob("*.mcap.part"))
    assert all(s["log_kept"] == (s["id"] in logs) for s in summaries)
    assert all(s["metrics"] and s["checks"] for s in summaries)  # the verdicts and metrics are all there
    monkeypatch.setattr(B, "run_local", lambda todo, *a, **k: todo and pytest.fail(f"ran again: {[j.id for j in todo]}"))
    run_batch(p, out, n_jobs=1, cache_dir=cache, quiet=True)  # done: the logs it does not keep are not missed


def test_a_record_mode_that_does_not_exist_is_refused_naming_the_key(tmp_path):
    p = tmp_path / "b.yaml"
    p.write_text(yaml.safe_dump({**SMALL, "record": "some"}))
    res = CliRunner().invoke(main, ["batch", str(p), "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "record" in res.output and "metrics" in res.output


def test_a_results_folder_that_is_a_symlink_and_a_part_that_is_not_parquet_are_refused(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "elsewhere").mkdir()
    (out / FOLDER).symlink_to(tmp_path / "elsewhere")
    with pytest.raises(UserError, match="symlink"):
        ResultStore(out)
    (out / FOLDER).unlink()
    (out / FOLDER).mkdir()
    (out / FOLDER / "part-000000.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(UserError, match="not a part of a batch's results") as err:
        ResultStore(out).summaries()
    assert err.value.file.endswith("part-000000.parquet")
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"status": ["completed"], "check.bounded": ["pass"]}), out / FOLDER / "part-000000.parquet")
    with pytest.raises(UserError, match="without a run id"):  # Parquet, but not ours: no id
        ResultStore(out).summaries()
    res = CliRunner().invoke(main, ["batch", str(ROOT / "scenarios" / "batch_ct_model_error.yaml"), "-o",
                                    str(tmp_path / "elsewhere"), "--compare", str(out)])
    assert res.exit_code == 2 and "without a run id" in res.output and "Traceback" not in res.output


def test_margins_that_are_nan_read_back_as_none():
    s = {**SUMMARIES[1], "margins": {"bounded": float("nan"), "converges": 0.1}}
    back = unflatten(flatten(s))
    assert back["margins"] == {"bounded": None, "converges": 0.1} and not math.isnan(back["margins"]["converges"])


def test_a_swept_key_of_numbers_and_strings_reads_back_as_it_was(tmp_path):
    store = ResultStore(tmp_path)
    mixed = [_summary(1, x=1.5), _summary(2, x="5ms"), _summary(3, x=None), _summary(4, x=[1, "a"])]
    for s in mixed:
        store.add(s)
    store.flush()
    back = ResultStore(tmp_path).summaries()
    assert [back[s["id"]]["swept"] for s in mixed] == [{"x": 1.5}, {"x": "5ms"}, {}, {"x": [1, "a"]}]
