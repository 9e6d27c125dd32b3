"""One config source: dataclasses with a documented field each, loaded from ``config/*.yaml``.

Declare fields with :func:`doc_field` so the docstring travels with the field (nodes declare ROS
parameters from the same fields, with the doc as the parameter description)::

    @dataclass
    class NoiseConfig:
        root_jitter_m: float = doc_field(0.02, "std of the root translation jitter [m]")

YAML files follow the ROS layout ``/<node>: {ros__parameters: {...}}``; nested dataclasses map to
nested dicts (``a.b`` as flat ROS parameter names).
"""

from __future__ import annotations

import dataclasses
import os
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from repho_ros.errors import InputError

T = TypeVar("T")
CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"


def doc_field(default: Any, doc: str, **kwargs) -> Any:
    """A dataclass field with a docstring; mutable defaults (lists/dicts) are copied per instance."""
    if isinstance(default, (list, dict, tuple)) and not isinstance(default, tuple):
        return dataclasses.field(default_factory=lambda d=default: type(d)(d), metadata={"doc": doc}, **kwargs)
    if dataclasses.is_dataclass(default) and isinstance(default, type):
        return dataclasses.field(default_factory=default, metadata={"doc": doc}, **kwargs)
    return dataclasses.field(default=default, metadata={"doc": doc}, **kwargs)


def field_docs(cls: type) -> dict[str, str]:
    """Flat ``name -> doc`` for every field of ``cls`` (nested as ``a.b``)."""
    out: dict[str, str] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        typ = hints.get(f.name)
        if dataclasses.is_dataclass(typ):
            for k, v in field_docs(typ).items():
                out[f"{f.name}.{k}"] = v
        else:
            out[f.name] = f.metadata.get("doc", "")
    return out


def flatten(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """Flat ``a.b -> value`` of a dataclass instance (lists kept as lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        val = getattr(cfg, f.name)
        if dataclasses.is_dataclass(val):
            out.update(flatten(val, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = val
    return out


def from_dict(cls: type[T], data: dict | None, source: str = "<dict>") -> T:
    """Build ``cls`` from a (possibly partial) nested dict; unknown keys raise :class:`InputError`."""
    data = dict(data or {})
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise InputError(source, f"unknown config keys {unknown} for {cls.__name__}; known: {sorted(names)}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        typ, val = hints.get(f.name), data[f.name]
        if dataclasses.is_dataclass(typ):
            kwargs[f.name] = from_dict(typ, val, f"{source}.{f.name}")
        else:
            kwargs[f.name] = _coerce(val, typ, f"{source}.{f.name}", _default_of(f))
    return cls(**kwargs)


def from_flat(cls: type[T], flat: dict[str, Any], source: str = "<params>") -> T:
    """Build ``cls`` from flat ``a.b -> value`` pairs (e.g. ROS parameters)."""
    nested: dict = {}
    for key, val in flat.items():
        node = nested
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = val
    return from_dict(cls, nested, source)


def _default_of(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _type_text(typ: Any, default: Any = None) -> str:
    """``float``, ``list of int``, ``tuple of 2 float``: how the error line names a field's type."""
    origin = typing.get_origin(typ) or typ
    if origin in (list, tuple):
        elem = _element_type(typ, default)
        size = f"{len(default)} " if origin is tuple and isinstance(default, tuple) else ""
        return f"{origin.__name__} of {size}{elem.__name__ if elem else 'values'}"
    return getattr(typ, "__name__", str(typ))


def _element_type(typ: Any, default: Any) -> type | None:
    """Element type of a list/tuple field: from ``list[int]`` / ``tuple[float, ...]``, else from the default's items."""
    args = [a for a in typing.get_args(typ) if a is not Ellipsis]
    if args and args[0] in (int, float, str, bool):
        return args[0]
    kinds = {type(v) for v in (default or ())}
    if kinds == {int, float}:
        return float
    return kinds.pop() if len(kinds) == 1 and next(iter(kinds)) in (int, float, str, bool) else None


def _scalar(val: Any, typ: type) -> Any:
    """``val`` as ``typ`` (int, float, str, bool), or raise ValueError. Numbers in text (YAML reads ``1e-3``
    as text) are accepted for floats; an integral float for an int; bool is never a number."""
    if typ is bool:
        if isinstance(val, bool):
            return val
    elif typ is str:
        if isinstance(val, str):
            return val
    elif isinstance(val, bool):
        pass
    elif typ is float:
        if isinstance(val, (int, float)):
            return float(val)
        if isinstance(val, str):
            return float(val.strip())  # ValueError on text that is no number
    elif typ is int:
        if isinstance(val, int):
            return val
        if isinstance(val, float) and val.is_integer():
            return int(val)
    raise ValueError


def _coerce(val: Any, typ: Any, source: str, default: Any = None) -> Any:
    """``val`` as the field type ``typ`` (list/tuple items typed from the annotation or the default), or an
    InputError naming ``source`` (the parameter), the expected type and the value."""
    origin = typing.get_origin(typ) or typ

    def fail() -> InputError:
        return InputError(source, f"expected {_type_text(typ, default)}, got {type(val).__name__} {val!r}")

    if origin in (list, tuple):
        if not isinstance(val, (list, tuple)):
            raise fail()
        elem = _element_type(typ, default)
        if origin is tuple and isinstance(default, tuple) and len(val) != len(default):
            raise fail()
        try:
            items = [v if elem is None else _scalar(v, elem) for v in val]
        except ValueError:
            raise fail() from None
        return origin(items)
    if origin is dict:
        if not isinstance(val, dict):
            raise fail()
        return val
    if typ in (int, float, str, bool):
        try:
            return _scalar(val, typ)
        except ValueError:
            raise fail() from None
    return val


def read_yaml_mapping(path: str | os.PathLike) -> dict:
    """The top-level mapping of a YAML settings file (an empty file gives ``{}``); InputError naming the
    file when it cannot be read or holds something else."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(path, f"cannot read YAML config: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(path, f"expected a YAML mapping of settings, got {type(data).__name__}")
    return data


def load_config(
    cls: type[T], path: str | os.PathLike | None = None, node: str | None = None, section: str | None = None
) -> T:
    """Load ``cls`` from a YAML file.

    Args:
        cls: the dataclass type.
        path: YAML file; None gives the defaults.
        node: top-level key (e.g. ``/tracker_node`` or ``tracker_node``); the ``ros__parameters``
            level below it is optional.
        section: a sub-key inside the parameters (e.g. ``train``).
    """
    if path is None:
        return cls()
    path = Path(path)
    data = read_yaml_mapping(path)
    if node is not None:
        data = data.get(node, data.get("/" + node.lstrip("/"), data.get(node.lstrip("/"), {})))
    data = data.get("ros__parameters", data)
    if section is not None:
        data = data.get(section, {})
    return from_dict(cls, data, str(path))
