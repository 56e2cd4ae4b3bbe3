"""Validation from a log alone: the checks (checks.py), the validator (validate.py), where each
claim comes from (claims.py) and the sampled loop's delay margins (margins.py)."""
