"""FMI variable names of a Block's parameters and ports, shared by the Python and the native
FMUs (no pythonfmu import: a native build does not need it)."""
from __future__ import annotations


def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """FMI names of the elements of a variable: x, x[1..n], x[1..k,1..n] (row-major)."""
    if shape == ():
        return [name]
    if len(shape) == 1:
        return [f"{name}[{i + 1}]" for i in range(shape[0])]
    return [f"{name}[{i + 1},{j + 1}]" for i in range(shape[0]) for j in range(shape[1])]
