"""Loading a scenario document: safe YAML, `--set key=value` overrides on dotted keys, and
the schema's errors as one UserError naming the file, the key path and what was expected."""
from __future__ import annotations

import copy

from pathlib import Path
from typing import Any

from pydantic import BaseModel, Tag, ValidationError

from .. import safe_yaml
from ..errors import UserError, did_you_mean, excerpt

def _loc(loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _walk(model_cls, loc):
    """(the location as the user wrote it, the field names of the model it ends in): pydantic's
    location without its union-member tags ('BuiltinFmu', 'str') and validator tags."""
    cls, members, out = model_cls, {}, []
    for part in loc:
        if isinstance(part, str) and ("[" in part or part == "function-after"):
            continue
        if isinstance(part, str) and part in members:  # the union member pydantic tried
            cls, members = members[part], {}
            continue
        out.append(part)
        if not (isinstance(part, int) or cls is None):
            cls, members = _field_model(cls, part)
    return tuple(out), (list(cls.model_fields) if cls else [])


def _tagged_members(ann) -> dict:
    """A tagged union's members by their tags (schema._kind): the model, or None for a value."""
    members: dict = {}
    for a in getattr(ann, "__args__", ()) or ():
        tag = next((m.tag for m in getattr(a, "__metadata__", ()) if isinstance(m, Tag)), None)
        if tag is not None:
            base = a.__origin__
            members[tag] = base if isinstance(base, type) and issubclass(base, BaseModel) else None
    return members


def _field_model(cls, part: str):
    """(the model field `part` of `cls` holds, or None; the union's members by name)."""
    f = cls.model_fields.get(part)
    if f is None:
        return None, {}
    ann = f.annotation
    cls = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
    members = _tagged_members(ann)
    if members:
        return next((m for m in members.values() if m is not None), cls), members
    args = [a for a in getattr(ann, "__args__", ()) or () if isinstance(a, type)]
    members = {a.__name__: (a if issubclass(a, BaseModel) else None) for a in args} if len(args) > 1 else {}
    for arg in args:
        if issubclass(arg, BaseModel):
            cls = arg
    return cls, members


def _pydantic_error(exc: ValidationError, file: str, model_cls) -> UserError:
    errors = exc.errors()
    # a typo first, then a missing key (a union's model member says more than its str member)
    err = next((e for e in errors if e["type"] == "extra_forbidden"),
               next((e for e in errors if e["type"] == "missing"), errors[0]))
    loc, _ = _walk(model_cls, err["loc"])
    key = _loc(loc)
    if err["type"] == "extra_forbidden":
        _, fields = _walk(model_cls, err["loc"][:-1])
        return UserError(f"unknown key {loc[-1]!r}{did_you_mean(loc[-1], fields)}", file=file, key=key)
    if err["type"] == "missing":
        return UserError("required key is missing", file=file, key=key)
    msg = err["msg"].removeprefix("Value error, ")
    return UserError(f"{msg[:300]} (got {excerpt(err.get('input'))})" if "got" not in msg else msg[:300], file=file,
                     key=key)


MAX_KEY_PARTS = 16


def _index(node: list, part: str, dotted: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise UserError(f"cannot set {excerpt(dotted)}: {excerpt(part)} is not an index of a list of {len(node)}",
                        key=dotted[:200])
    return int(part)


def set_dotted(doc: dict, dotted: str, value: Any) -> None:
    """doc['a']['b'] = value for 'a.b' (creates sections; list indices allowed: 'a.0.b').
    A guard's key is itself dotted: 'guards.plant.dq' sets doc['guards']['plant.dq']."""
    parts = dotted.split(".")
    if len(parts) > MAX_KEY_PARTS or len(dotted) > 1000:
        raise UserError(f"a key of at most {MAX_KEY_PARTS} parts and 1000 characters is expected, got "
                        f"{len(parts)} parts, {len(dotted)} characters", key=dotted[:200])
    if parts[0] == "guards" and len(parts) > 2:
        parts = ["guards", ".".join(parts[1:])]
    node = doc
    for p in parts[:-1]:
        if isinstance(node, list):
            node = node[_index(node, p, dotted)]
        else:
            node = node.setdefault(p, {})
        if not isinstance(node, (dict, list)):
            raise UserError(f"cannot set {dotted!r}: {p!r} is not a section", key=dotted)
    if isinstance(node, list):
        node[_index(node, parts[-1], dotted)] = value
    else:
        node[parts[-1]] = value


_PARSED: dict[tuple, dict] = {}  # (path, inode, size, mtime [ns]) -> the file's mapping, per process


def read_yaml_mapping(path: str | Path, what: str = "scenario file") -> dict:
    """Safe-load a YAML file whose top level is a mapping (scenarios, batches, suites): a copy of the
    mapping, parsed once per process and version of the file (a batch loads its base for every run)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what} not found", file=str(path))
    st = path.stat()
    key = (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _PARSED:
        try:
            doc = safe_yaml.load(path.read_text(), file=str(path))
        except UnicodeDecodeError:
            raise UserError("not a text file", file=str(path)) from None
        if not isinstance(doc, dict):
            raise UserError("expected a mapping of keys at the top level", file=str(path))
        _PARSED[key] = doc
    return copy.deepcopy(_PARSED[key])


def validated(model_cls, doc: dict, path: str | Path):
    """doc as a `model_cls` (pydantic), or a UserError naming the file and the key."""
    try:
        return model_cls.model_validate(doc)
    except ValidationError as exc:
        raise _pydantic_error(exc, str(path), model_cls) from None


def load_document(path: str | Path, overrides: list[str] | dict | None = None) -> dict:
    """Safe-load a YAML scenario and apply `key.path=value` overrides (values parsed as YAML)."""
    doc = read_yaml_mapping(path)
    from_cli = not isinstance(overrides, dict)  # --set on the command line, else a batch's or a suite's
    items = overrides.items() if not from_cli else [split_override(o) for o in (overrides or [])]
    for key, value in items:
        try:
            set_dotted(doc, key, value)
        except UserError as exc:  # the override's mistake, not the file's
            if from_cli:
                raise UserError(exc.detail, key=f"--set {str(exc.key)[:200]}") from None
            raise exc.in_file(str(path)) from None
    return doc


def split_override(text: str):
    if "=" not in text:
        raise UserError(f"expected dotted.key=value, got {excerpt(text)}", key="--set")
    key, raw = text.split("=", 1)
    try:
        return key.strip(), safe_yaml.load(raw)
    except UserError:
        raise UserError(f"cannot parse the value of {key[:80]!r}", key="--set") from None
