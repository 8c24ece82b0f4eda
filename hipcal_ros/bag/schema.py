"""Message definitions as rosbag2 embeds them in MCAP schemas, and RIHS01 type hashes."""
from __future__ import annotations

import functools
import json
import os
import pathlib
import re
import sys

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80
_TYPE_TOKEN = re.compile(r"^([A-Za-z0-9_/]+)")


def normalize_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/Type`` or ``pkg/msg/Type`` -> (pkg, kind, Type)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f"not a ROS type name: {type_name!r}")


def share_dirs() -> list[pathlib.Path]:
    """Where installed interface packages keep share/<pkg>/msg (AMENT_PREFIX_PATH, then venv)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [pathlib.Path(p, "share") for p in dict.fromkeys(prefixes)]


def _interface_file(type_name: str, suffix: str) -> pathlib.Path:
    pkg, kind, name = normalize_type(type_name)
    for share in share_dirs():
        path = share / pkg / kind / f"{name}{suffix}"
        if path.is_file():
            return path
    raise FileNotFoundError(f"no {name}{suffix} of {pkg} under {[str(s) for s in share_dirs()]}")


def dependencies(pkg: str, text: str) -> list[str]:
    """Types a .msg text uses, in order of first use, as ``pkg/msg/Type``.

    Constants need no special case: their types are always primitive.
    """
    found: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        match = _TYPE_TOKEN.match(words[0])
        if not match:
            continue
        base = match.group(1)
        if base in PRIMITIVES or base.startswith("string") or base.startswith("wstring"):
            continue
        if "/" in base:
            dep_pkg, dep_name = base.split("/")[0], base.split("/")[-1]
        elif base == "Header":
            dep_pkg, dep_name = "std_msgs", "Header"
        else:
            dep_pkg, dep_name = pkg, base
        full = f"{dep_pkg}/msg/{dep_name}"
        if full not in found:
            found.append(full)
    return found


@functools.cache
def msg_text(type_name: str) -> str:
    """The .msg text of one type as installed."""
    return _interface_file(type_name, ".msg").read_text()


@functools.cache
def msgdef(type_name: str) -> str:
    """rosbag2's schema data: the type's text, then each dependency (depth-first, once) after
    a line of 80 '=' and ``MSG: pkg/Type``."""
    pkg, _, _ = normalize_type(type_name)
    parts = [msg_text(type_name)]
    seen = {f"{pkg}/msg/{normalize_type(type_name)[2]}"}

    def visit(dep_of_pkg: str, text: str) -> None:
        for dep in dependencies(dep_of_pkg, text):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, _, dep_name = normalize_type(dep)
            dep_text = msg_text(dep)
            parts.append(f"\n{SEPARATOR}\nMSG: {dep_pkg}/{dep_name}\n{dep_text}")
            visit(dep_pkg, dep_text)

    visit(pkg, parts[0])
    return "".join(parts)


@functools.cache
def type_hash(type_name: str) -> str:
    """The RIHS01 hash rosidl computed for the type, or '' when it is not installed."""
    pkg, kind, name = normalize_type(type_name)
    try:
        data = json.loads(_interface_file(type_name, ".json").read_text())
    except (FileNotFoundError, ValueError):
        return ""
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == f"{pkg}/{kind}/{name}":
            return entry.get("hash_string", "")
    return ""
