"""Sensitivity is a measured figure: the corpus of tests/sensitivity.py bisected on real runs, each
threshold beside its independent prediction, and the table in docs/checks.md kept equal to it."""
import pytest

import sensitivity as S


@pytest.fixture(scope="module")
def rows(tmp_path_factory, cache):
    return S.corpus(tmp_path_factory.mktemp("sensitivity"), cache)


def test_the_table_in_the_docs_is_the_corpus(rows):
    assert S.current() == S.table(rows), "regenerate: .venv/bin/python tests/sensitivity.py"


def test_each_threshold_is_where_its_independent_prediction_puts_it(rows):
    """Within one bisection step (latency) or 3 % (model error, payload), and a claim that holds over
    the whole range is predicted to hold there too."""
    predicted = [r for r in rows if r["how"]]
    assert len(predicted) >= 12
    for r in predicted:
        where = (r["scenario"], r["claim"], r["degradation"])
        if r["predicted"] is None:
            assert r["measured"] is None, where
            continue
        assert r["measured"] is not None, where
        slack = r["resolution"] + 0.02 * r["predicted"] if r["unit"] == "periods" else 0.03 * r["predicted"]
        assert abs(r["measured"] - r["predicted"]) <= slack, (where, r["measured"], r["predicted"])


def test_error_dynamics_is_the_sharpest_claim_of_computed_torque(rows):
    """What the issue asked for: 5 ms of latency or a 50 % model error never pass [14.25]; the error
    equation fails first for every degradation, far below where convergence or the rate do."""
    ct = {(r["claim"], r["degradation"]): r["measured"] for r in rows if "computed_torque" in r["scenario"]}
    for what, bound in (("actuator latency", 1e6), ("model error", 0.05), ("unknown payload", 0.01)):
        sharp = ct[("error_dynamics", what)]
        assert sharp is not None and sharp < bound, what
        for claim in ("exponential_rate", "converges"):
            other = ct[(claim, what)]
            assert other is None or other > 10 * sharp, (claim, what)
