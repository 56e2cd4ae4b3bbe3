"""YAML from someone else, read with limits: a document is data, small, and unambiguous.

- aliases: the document expanded (every alias counted as a copy of what it names) may hold at
  most MAX_NODES nodes, and nest at most MAX_DEPTH deep (a "billion laughs" or a 20000-deep
  list is refused with a short message, before anything is built);
- duplicate keys in a mapping are refused (YAML says keys are unique; PyYAML keeps the last);
- numbers as YAML 1.2 reads them: `1e3` and `-2E-3` are floats (YAML 1.1 wants a dot);
- at most MAX_CHARS characters, none of them a control character YAML forbids (a NUL, a BEL: the
  reader's message, at its line), and no integer longer than Python reads (4300 digits).
"""
from __future__ import annotations

import re

import yaml

from .errors import UserError

MAX_NODES = 200_000
MAX_DEPTH = 64
MAX_CHARS = 1_000_000  # a scenario, batch, suite or map is a page of text, not megabytes


class _Loader(yaml.SafeLoader):
    def construct_mapping(self, node, deep=False):
        return _construct_mapping(self, node, deep)


# YAML 1.2 core schema floats (1e3, .5, 1.): the resolver is keyed by first character
_FLOAT = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$")
_Loader.yaml_implicit_resolvers = {k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
                                   for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
# an integer stays an integer: the int resolver comes first for digits-only text
for _k in list("-+0123456789"):
    _Loader.yaml_implicit_resolvers[_k].sort(key=lambda tr: tr[0] != "tag:yaml.org,2002:int")


def _construct_mapping(loader, node, deep=False):
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(None, None, "a mapping key must be a plain value",
                                                    key_node.start_mark) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {str(key)[:40]!r} (first at line {seen[key] + 1})", key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep)



def _check_size(node) -> None:
    """Count the nodes of the expanded document (aliases as copies) and its depth, stopping at
    the limits."""
    count = 0
    stack = [(node, 1)]
    while stack:
        n, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise UserError(f"the document expands to more than {MAX_NODES} values (aliases included): refused")
        if depth > MAX_DEPTH:
            raise UserError(f"the document nests deeper than {MAX_DEPTH} levels: refused")
        if isinstance(n, yaml.SequenceNode):
            stack.extend((c, depth + 1) for c in n.value)
        elif isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                stack.append((k, depth + 1))
                stack.append((v, depth + 1))


def load(text: str, file: str | None = None):
    """The document in `text` (None when empty), or a UserError naming `file`, the line and
    the problem in a few words."""
    if len(text) > MAX_CHARS:
        raise UserError(f"the document has {len(text)} characters, more than {MAX_CHARS}: refused", file=file)
    loader = None
    try:
        loader = _Loader(text)  # its reader refuses a control character here
        node = loader.get_single_node()
        if node is None:
            return None
        _check_size(node)
        return loader.construct_document(node)
    except UserError as exc:
        raise UserError(exc.detail, file=file) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = str(getattr(exc, "problem", None) or exc)[:200]
        raise UserError(f"malformed YAML{where}: {problem}", file=file) from None
    except RecursionError:
        raise UserError(f"the document nests deeper than {MAX_DEPTH} levels: refused", file=file) from None
    except ValueError as exc:  # an integer of thousands of digits (Python's int() limit)
        raise UserError(f"a value cannot be read: {str(exc)[:120]}", file=file) from None
    finally:
        if loader is not None:
            loader.dispose()


class _Dumper(yaml.SafeDumper):
    pass


# the same resolvers: a string that reads as a number here ('1e3') is written quoted
_Dumper.yaml_implicit_resolvers = _Loader.yaml_implicit_resolvers


def dump(doc) -> str:
    """`doc` as YAML that `load` reads back equal."""
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False)
