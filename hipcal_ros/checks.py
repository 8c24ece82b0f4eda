"""Input checks shared by ``hipcal solve`` and ``hipcal reprocess`` (and a node started
alone): why a run cannot start, as one line, found before anything is created or started.
No rclpy here (``hipcal solve`` runs without it)."""
from __future__ import annotations

import errno
import os
import pathlib
import tempfile

import yaml

#: An --out whose file system has less free space than this is refused before the run
#: starts, as full: below it not even the first chunk of a bag would fit.
MIN_FREE_BYTES = 64 << 10


def check_input(bag) -> str | None:
    """Why ``bag`` cannot be reprocessed (None: it can), before anything is started: no such
    path, not MCAP, no messages, or a contract topic holding another type than the contract's
    (a GyroBlock on the ephemeris topic would reach a node that cannot read it)."""
    from .bag import BagReader, BagReadError
    path = pathlib.Path(bag)
    if not path.exists():
        return f"{bag}: no such bag directory or .mcap file"
    try:
        reader = BagReader(path)
    except BagReadError as exc:
        return str(exc)
    except OSError as exc:
        return f"{bag}: {exc}"
    if not reader.message_count:
        return f"{bag}: the bag holds no messages"
    return check_topic_types(bag, {name: info.type for name, info in reader.topics.items()})


def check_topic_types(bag, types: dict[str, str]) -> str | None:
    """Why the topics of ``bag`` (name -> type) do not fit the contract: the first contract
    topic whose type is another (None: all fit; topics outside the contract are not judged)."""
    from .bag.schema import normalize_type
    from .topics import BY_NAME
    for name in sorted(types):
        topic = BY_NAME.get(name)
        if topic is None:
            continue
        try:
            found = "/".join(normalize_type(types[name]))
        except ValueError:
            found = types[name]
        if found != topic.type:
            return (f"{bag}: topic {name} holds {found}, but the contract's type is "
                    f"{topic.type}")
    return None


def check_params_file(params) -> str | None:
    """Why ``params`` is not a usable ROS params file (None: it is): missing, unreadable,
    not YAML, or not a mapping of node names to ``ros__parameters``."""
    path = pathlib.Path(params)
    if not path.is_file():
        return f"params file {params}: no such file"
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        return f"params file {params}: {exc.strerror or exc}"
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        return f"params file {params}: not YAML{where}: {problem}"
    if doc is None:
        return None
    if not isinstance(doc, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("ros__parameters", {}), dict)
            for v in doc.values()):
        return (f"params file {params}: not a ROS params file (expected NODE: "
                "{ros__parameters: {NAME: VALUE}})")
    return None


def _existing_ancestor(path: pathlib.Path) -> pathlib.Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_out(out, what: str = "bag directory") -> str | None:
    """Why ``out`` cannot be written (None: it can), without leaving anything behind: a file
    where a directory must go, a non-empty directory, a read-only or full file system."""
    out = pathlib.Path(out)
    if out.exists() and not out.is_dir():
        return f"--out {out} is a file, not a {what}; choose a new or empty directory"
    if out.is_dir() and any(out.iterdir()):
        return f"--out {out} exists and is not empty; choose another --out"
    base = _existing_ancestor(out)
    if not base.is_dir():
        return f"--out {out}: {base} is a file, not a directory"
    # a probe file, removed at once: the only sure test of read-only mounts, permissions and
    # a full disk (the directories to create would fail alike)
    try:
        fd, probe = tempfile.mkstemp(prefix=".hipcal-probe-", dir=base)
    except OSError as exc:
        return f"--out {out}: cannot write in {base}: {exc.strerror or exc}"
    try:
        os.write(fd, b"\0" * 4096)
    except OSError as exc:
        return f"--out {out}: cannot write in {base}: {exc.strerror or exc}"
    finally:
        os.close(fd)
        os.unlink(probe)
    stat = os.statvfs(base)
    free = stat.f_bavail * stat.f_frsize
    if free < MIN_FREE_BYTES:
        return (f"--out {out}: {os.strerror(errno.ENOSPC)} on its file system ({free} bytes "
                f"free, at least {MIN_FREE_BYTES} needed)")
    return None


def check_run(bag, out, params=None) -> str | None:
    """Why a run of ``bag`` into ``out`` with ``params`` cannot start (None: it can); checked
    before anything is created or started, by reprocess and solve alike."""
    return (check_out(out) or check_input(bag)
            or (check_params_file(params) if params else None))

