"""Scenario documents in three roles: the schema (schema.py), loading and `--set` (load.py),
and the checked scenario with its expansion into a System (expand.py)."""
from .expand import Scenario
from .load import load_document, set_dotted

__all__ = ["Scenario", "load_document", "set_dotted"]
