"""The small typed hierarchy every error of mocosim passes through.

UserError (exit 2): the user's input is wrong; the message names the file, the key and what was
expected. RunError (exit 1): a run ended early; the message names the unit, variable and time.
"""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable


class MocosimError(Exception):
    """Base of mocosim's errors."""


class UserError(MocosimError):
    """Bad input: a scenario, a log, an FMU or a command-line value. Exit code 2."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        self.file, self.key, self.detail = file, key, message
        where = ": ".join(printable(x) for x in (file, key) if x)
        super().__init__(printable(f"{where}: {message}" if where else message, keep_newlines=True))

    def in_file(self, file: str) -> "UserError":
        """This error naming `file` (the scenario a deeper layer did not know), unless it names one."""
        return self if self.file else UserError(self.detail, file=file, key=self.key)


class StopRequested(MocosimError):
    """A unit asked to end the simulation (FMI 3 terminateSimulation, FMI 2 fmi2Discard with
    fmi2Terminated): the run ends as completed at `t_ns`, the last instant every unit reached."""

    def __init__(self, unit: str, t_ns: int, detail: str, reached_s: float | None = None):
        self.unit, self.t_ns, self.detail = unit, t_ns, detail
        self.reached_s = reached_s  # the unit's last successful time (FMI 2), when it says
        super().__init__(f"unit {unit!r} asked to end the simulation at t = {t_ns * 1e-9:.9g} s ({detail})")


class RunError(MocosimError):
    """A fault inside a run (FMU error status, exception, non-finite output, divergence)."""

    def __init__(self, message: str, *, unit: str | None = None, variable: str | None = None,
                 t_ns: int | None = None):
        self.unit, self.variable, self.t_ns, self.message = unit, variable, t_ns, message
        parts = []
        if unit:
            parts.append(f"unit {unit!r}")
        if variable:
            parts.append(f"variable {variable!r}")
        if t_ns is not None:
            parts.append(f"t = {t_ns / 1e9:.9g} s")
        super().__init__(f"{', '.join(parts)}: {message}" if parts else message)


def did_you_mean(word: str, choices: Iterable[object]) -> str:
    """' (did you mean 'x'?)' or a list of the valid choices."""
    names = sorted(map(str, choices))
    close = difflib.get_close_matches(str(word), names, n=3, cutoff=0.5)
    valid = f"valid: {', '.join(names)}" if names and len(names) <= 20 else ""
    if close:
        return f" (did you mean {' or '.join(repr(c) for c in close)}?{' ' + valid if valid else ''})"
    return f" ({valid})" if valid else ""


def excerpt(value: object, limit: int = 80) -> str:
    """repr(value), cut to `limit` characters: a message quotes the input, it does not echo it."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


# C0 and C1 control characters (and DEL), which would clear a terminal, retitle its window, draw a
# fake line or make an XML document ill-formed: written as escapes wherever mocosim prints or
# writes text that came from a file (a log's scenario name, a reason, a key); tab and newline
# kept where a text may have them (`keep_newlines`)
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")
_CONTROL_ALL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def printable(text: object, keep_newlines: bool = False) -> str:
    """`text` with every control character as its \\xNN escape (tab and newline too, unless
    `keep_newlines`)."""
    pattern = _CONTROL if keep_newlines else _CONTROL_ALL
    return pattern.sub(lambda m: f"\\x{ord(m.group()):02x}", str(text))
