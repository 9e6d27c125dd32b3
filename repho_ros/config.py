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


def to_dict(cfg: Any) -> dict:
    """Nested plain dict of a dataclass instance."""
    return dataclasses.asdict(cfg)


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
            kwargs[f.name] = _coerce(val, typ, f"{source}.{f.name}")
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


def _coerce(val: Any, typ: Any, source: str) -> Any:
    origin = typing.get_origin(typ)
    if typ is float and isinstance(val, (int, float)) and not isinstance(val, bool):
        return float(val)
    if typ is int and isinstance(val, bool):
        raise InputError(source, f"expected int, got bool {val}")
    if origin in (list, tuple) and isinstance(val, (list, tuple)):
        return origin(val)
    if typ in (int, str, bool) and not isinstance(val, typ):
        raise InputError(source, f"expected {typ.__name__}, got {type(val).__name__} {val!r}")
    return val


def load_config(cls: type[T], path: str | os.PathLike | None = None, node: str | None = None,
                section: str | None = None) -> T:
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
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(path, f"cannot read YAML config: {exc}") from None
    if node is not None:
        data = data.get(node, data.get("/" + node.lstrip("/"), data.get(node.lstrip("/"), {})))
    data = data.get("ros__parameters", data)
    if section is not None:
        data = data.get(section, {})
    return from_dict(cls, data, str(path))
