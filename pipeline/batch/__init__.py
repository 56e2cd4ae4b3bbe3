"""Many runs: batch files and sweeps (sweep.py), their execution (batch.py, batch_dask.py), the
summary and report (report.py), the gate (gate.py) and margin searches (margin.py)."""
