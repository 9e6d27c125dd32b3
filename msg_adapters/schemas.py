"""Standard ROS 2 message definitions and CDR (de)serialisation without rclpy.

Messages are handled as plain data: nested ``dict`` / ``list`` values when encoding, attribute
objects (``msg.header.stamp.sec``) when decoding, serialised to and from CDR bytes with the
standard ``.msg`` definitions through ``mcap_ros2`` (the same bytes rclpy puts on the wire, without
rclpy's trailing padding). The ``.msg`` files come from the installed interface packages
(``<prefix>/share/<pkg>/msg/<Type>.msg`` on ``AMENT_PREFIX_PATH`` or the Python prefix), so this
module imports no ``rclpy`` and no ``*_msgs`` package.

:func:`message_definition` concatenates a type's definition the way rosbag2 stores it in MCAP
(``ros2msg`` schema encoding): the type's text, then for each dependency a line of 80 ``=``,
``MSG: pkg/Type`` and its text.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from repho_ros.errors import InputError

_PRIMITIVES = {
    "bool",
    "byte",
    "char",
    "float32",
    "float64",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "string",
    "wstring",
}
_SEPARATOR = "=" * 80


def share_dirs() -> list[Path]:
    """Install prefixes' ``share`` folders to search, AMENT_PREFIX_PATH first, then the Python prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    out: list[Path] = []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in out:
            out.append(d)
    return out


def split_type(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``(pkg, Type)``; raises :class:`InputError` otherwise."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise InputError(type_name, "not a message type name (expected pkg/msg/Type)")


def full_type(type_name: str) -> str:
    """Normalise to ``pkg/msg/Type``."""
    pkg, name = split_type(type_name)
    return f"{pkg}/msg/{name}"


@functools.cache
def _msg_file(pkg: str, name: str) -> Path:
    for share in share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise InputError(f"{pkg}/msg/{name}", f"message definition not found in {[str(s) for s in share_dirs()]}")


def _dependencies(pkg: str, text: str) -> list[str]:
    """Referenced non-primitive types of a ``.msg`` text, as ``pkg/Type``, in order of appearance."""
    out: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.split()
        if len(fields) < 2 or "=" in fields[1] or (len(fields) > 2 and fields[2].startswith("=")):
            continue  # constants
        typ = re.sub(r"\[[^\]]*\]$", "", fields[0])
        typ = re.sub(r"<=\d+$", "", typ)
        if typ in _PRIMITIVES:
            continue
        if "/" in typ:
            dep_pkg, dep_name = typ.split("/")[0], typ.split("/")[-1]
        elif typ == "Header":
            dep_pkg, dep_name = "std_msgs", "Header"
        else:
            dep_pkg, dep_name = pkg, typ
        dep = f"{dep_pkg}/{dep_name}"
        if dep not in out:
            out.append(dep)
    return out


@functools.cache
def message_definition(type_name: str) -> str:
    """The rosbag2-style concatenated definition of ``type_name`` (``pkg/msg/Type``)."""
    pkg, name = split_type(type_name)
    text = _msg_file(pkg, name).read_text()
    order: list[tuple[str, str]] = []
    seen: set[str] = set()

    def visit(dep: str) -> None:
        if dep in seen:
            return
        seen.add(dep)
        dpkg, dname = dep.split("/")
        dtext = _msg_file(dpkg, dname).read_text()
        order.append((dep, dtext))
        for sub in _dependencies(dpkg, dtext):
            visit(sub)

    for dep in _dependencies(pkg, text):
        visit(dep)
    return text + "".join(f"\n{_SEPARATOR}\nMSG: {dep}\n{dtext}" for dep, dtext in order)


@functools.cache
def type_hash(type_name: str) -> str:
    """The ROS 2 type hash (``RIHS01_<hex>``) from the package's ``<Type>.json``, or "" if absent."""
    pkg, name = split_type(type_name)
    for share in share_dirs():
        path = share / pkg / "msg" / f"{name}.json"
        if path.is_file():
            try:
                hashes = json.loads(path.read_text()).get("type_hashes", [])
            except (OSError, ValueError):
                return ""
            for item in hashes:
                if item.get("type_name") == full_type(type_name):
                    return str(item.get("hash_string", ""))
    return ""


@functools.cache
def encoder(type_name: str) -> Callable[[Any], bytes]:
    """CDR encoder ``fn(msg) -> bytes`` for nested dicts / attribute objects of ``type_name``."""
    from mcap_ros2._dynamic import serialize_dynamic

    name = full_type(type_name)
    return serialize_dynamic(name, message_definition(name))[name]


@functools.cache
def decoder(type_name: str) -> Callable[[bytes], Any]:
    """CDR decoder ``fn(bytes) -> message`` (attribute access, field names as in the .msg)."""
    from mcap_ros2._dynamic import generate_dynamic

    name = full_type(type_name)
    return generate_dynamic(name, message_definition(name))[name]


def encode(type_name: str, msg: Any) -> bytes:
    """Serialise ``msg`` (nested dicts/lists) as CDR ``type_name``."""
    return encoder(type_name)(msg)


def decode(type_name: str, data: bytes, source: str = "<bytes>") -> Any:
    """Deserialise CDR ``data``; bad bytes raise :class:`InputError` naming ``source``."""
    try:
        return decoder(type_name)(bytes(data))
    except InputError:
        raise
    except Exception as exc:  # the CDR reader raises several types on short/garbled data
        raise InputError(source, f"cannot decode as {full_type(type_name)}: {exc.__class__.__name__}: {exc}") from None
