"""The co-simulation core: the system (system.py), its plan (plan.py), the fixed-step master
(master.py), checkpoints (checkpoint.py) and the FMI calls (fmi.py, the only module that imports fmpy)."""
