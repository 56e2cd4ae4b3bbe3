"""Validation from a log alone: the pure checks (checks.py), a logged run's data (rundata.py), the
check adapters that feed one from the other (adapters.py), the verdict rules (validate.py), the
reports (reports.py), where each claim comes from (claims.py) and the sampled loop's delay margins
(margins.py)."""
