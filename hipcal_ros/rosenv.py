"""Process environment for DDS: keep discovery on this machine unless the user asked otherwise,
and give each multi-process run a ROS_DOMAIN_ID of its own.

Across hosts (HIPCAL_DDS_INTERFACES): the generated Fast DDS profile carries a UDPv4
transport bound to the named addresses only, and no shared-memory transport, so that every
byte goes over the network the user chose; discovery is then SUBNET unless set otherwise.

Imported (and applied) before rclpy.init, since the rmw reads these variables at context start.

Domain ids are reserved with ``ros-domain-coordinator`` (what ROS 2's own tests use): a run
binds the local TCP port 32768 + id for as long as it lives, so two runs started at the same
moment can never pick the same id, and an id is free again when its run ends, however it
ends. A node started alone (``hipcal-<node>``) reserves nothing and uses the user's
ROS_DOMAIN_ID (default 0), so that nodes started by hand in several shells find each other.
"""
from __future__ import annotations

import contextlib
import os

DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DOMAIN_VAR = "ROS_DOMAIN_ID"
#: Fast DDS reads its default participant profile (our lease) from the file these name.
PROFILES_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: How long a silent participant stays in the graph, s (HIPCAL_DDS_LEASE_S overrides).
LEASE_VAR = "HIPCAL_DDS_LEASE_S"
#: Fast DDS's own default is 20 s: a node paused longer (SIGSTOP, a debugger, a laptop lid)
#: was dropped from the graph, its DDS readers unmatched and what was in flight to them lost
#: (issue 19). A paused process is not a crashed one: it keeps its matches for this long. A
#: crash is still seen at once where a supervisor (reprocess, launch) watches the process.
DEFAULT_LEASE_S = 300.0
#: IPv4 addresses (commas between) of this host's interfaces that DDS may use, and no other.
INTERFACES_VAR = "HIPCAL_DDS_INTERFACES"
#: Run domains are 1..RUN_DOMAIN_IDS (ros-domain-coordinator's range; 0 stays the user's).
RUN_DOMAIN_IDS = 100
#: Highest ROS_DOMAIN_ID Fast DDS maps to ports on one host.
MAX_DOMAIN_ID = 232

_reservations: list[tuple[int, contextlib.ExitStack]] = []
_run_id: int | None = None


def localhost_discovery(strict: bool = True) -> None:
    """Default DDS discovery to LOCALHOST (SUBNET when HIPCAL_DDS_INTERFACES names
    interfaces); an explicit user setting wins. Also gives the participant the pause-tolerant
    lease and the interfaces (:func:`lease_profile`). Interfaces that cannot be honoured
    raise ValueError (``strict=False``: at a module's import, where the node's ``run`` says
    it in one line later), discovery then LOCALHOST: never wider than the user asked."""
    try:
        use_lease_profile(os.environ)
    except ValueError:
        os.environ.setdefault(DISCOVERY_VAR, "LOCALHOST")
        if strict:
            raise
        return
    os.environ.setdefault(DISCOVERY_VAR, default_discovery(os.environ))
    try:
        check_range(os.environ)
    except ValueError:
        if strict:
            raise


def check_range(env) -> None:
    """ValueError when HIPCAL_DDS_INTERFACES names interfaces and the discovery range keeps
    to this machine: discovery would look for peers on 127.0.0.1, which the profile leaves
    out, and every node would wait for peers it can never find."""
    if interfaces(env) and env.get(DISCOVERY_VAR, "").strip().upper() in ("LOCALHOST", "OFF"):
        raise ValueError(f"{INTERFACES_VAR} names interfaces, and "
                         f"{DISCOVERY_VAR}={env[DISCOVERY_VAR]} keeps discovery off them: "
                         "set it to SUBNET (--discovery subnet), or unset one of the two")


def default_discovery(env) -> str:
    """The discovery range when the user set none: SUBNET where HIPCAL_DDS_INTERFACES names
    interfaces (LOCALHOST would look for peers on 127.0.0.1, which the profile excludes),
    else LOCALHOST."""
    return "SUBNET" if env.get(INTERFACES_VAR, "").strip() else "LOCALHOST"


def interfaces(env=None) -> list[str]:
    """The IPv4 addresses of HIPCAL_DDS_INTERFACES (in ``env``, default this process's), in
    their order; ValueError naming the first that is not one."""
    import ipaddress
    value = (os.environ if env is None else env).get(INTERFACES_VAR, "")
    addresses = []
    for part in (p.strip() for p in value.split(",")):
        if not part:
            continue
        try:
            addresses.append(str(ipaddress.IPv4Address(part)))
        except ValueError:
            raise ValueError(f"{INTERFACES_VAR}={value!r}: {part!r} is not an IPv4 address "
                             "(the address of one of this host's interfaces)") from None
    return addresses


def use_lease_profile(env) -> None:
    """Point ``env`` at the lease profile (of this process's variables) unless it names a
    Fast DDS profile already (a bad HIPCAL_DDS_LEASE_S: one line saying so, and Fast DDS's
    own lease). HIPCAL_DDS_INTERFACES that cannot be honoured (a bad address, a profile of
    the user's own, no profile written) raise ValueError: DDS on other interfaces than the
    user named must not start."""
    import sys
    wanted = interfaces()
    if any(env.get(v) for v in PROFILES_VARS):
        own = next(env[v] for v in PROFILES_VARS if env.get(v))
        if wanted and not _ours(own):
            raise ValueError(f"{INTERFACES_VAR} is set, and so is a Fast DDS profile of your "
                             f"own ({own}), which decides the transports: name the addresses "
                             f"in that profile (interfaceWhiteList) and unset {INTERFACES_VAR}, "
                             f"or unset {PROFILES_VARS[0]}")
        return
    for address in wanted:
        check_local(address)
    try:
        profile = lease_profile()
    except ValueError as exc:
        print(f"hipcal: {exc}; using Fast DDS's default lease", file=sys.stderr, flush=True)
        if not wanted:
            return
        profile = lease_profile(lease=None)
    if profile:
        for var in PROFILES_VARS:
            env[var] = profile
    elif wanted:
        raise ValueError(f"{INTERFACES_VAR}: the Fast DDS profile that binds DDS to "
                         f"{', '.join(wanted)} could not be written in the temporary directory")


def check_local(address: str) -> None:
    """ValueError when ``address`` is not one of this host's (Fast DDS would whitelist an
    interface that is not there and have none to talk on: every node waiting, silent)."""
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind((address, 0))
        except OSError as exc:
            raise ValueError(f"{INTERFACES_VAR}: {address} is not an address of this host "
                             f"({exc.strerror}; `ip -4 addr` lists them)") from None


def _ours(profile: str) -> bool:
    """Whether ``profile`` is one :func:`lease_profile` wrote (for this run, by its parent)."""
    return os.path.basename(profile).startswith("hipcal-fastdds-lease-")


def _lease_spec() -> tuple[float, dict[str, float]]:
    """HIPCAL_DDS_LEASE_S as (the lease of every process, the leases of named nodes): a
    number of seconds, or ``node=seconds`` entries (and at most one bare number), commas
    between, e.g. ``recorder=3``: only that node's participant is dropped 3 s after it falls
    silent (a test pausing one node keeps the others' pause tolerance on a loaded machine)."""
    value = os.environ.get(LEASE_VAR, "").strip()
    default, named = DEFAULT_LEASE_S, {}
    for part in (p.strip() for p in value.split(",")):
        if not part:
            continue
        name, _, seconds = part.rpartition("=")
        try:
            lease = float(seconds)
        except ValueError:
            raise ValueError(f"{LEASE_VAR}={value!r} is not a number of seconds (or "
                             "node=seconds entries)") from None
        if not lease > 0:
            raise ValueError(f"{LEASE_VAR}={value!r} must be > 0")
        if name:
            named[name.strip()] = lease
        else:
            default = lease
    return default, named


def lease_s(node: str | None = None) -> float:
    """The participant lease of hipcal processes (of ``node``'s, when HIPCAL_DDS_LEASE_S
    names it), s; default 300."""
    default, named = _lease_spec()
    return named.get(node, default) if node else default


def node_lease(node: str) -> None:
    """Give the process of ``node`` its own lease where HIPCAL_DDS_LEASE_S names it: the
    run's profile (set for every child by :func:`child_env`) is replaced by this node's; a
    profile of the user's own stays. Before rclpy.init."""
    if node not in _lease_spec()[1]:
        return
    current = next((os.environ[v] for v in PROFILES_VARS if os.environ.get(v)), "")
    if current and not _ours(current):
        return
    profile = lease_profile(node)
    if profile:
        for var in PROFILES_VARS:
            os.environ[var] = profile


#: ``lease_profile(lease=...)`` default: the lease of :func:`lease_s`.
_LEASE_OF_ENV = -1.0


def lease_profile(node: str | None = None,
                  lease: float | None = _LEASE_OF_ENV) -> str | None:
    """A Fast DDS XML profile file whose default participant has the lease :func:`lease_s`
    (announced every lease/10, at most every 3 s; ``lease=None``: Fast DDS's own) and, where
    HIPCAL_DDS_INTERFACES names addresses (:func:`transport_xml`), only a UDPv4 transport on
    them; None when it cannot be written."""
    import tempfile
    if lease == _LEASE_OF_ENV:
        lease = lease_s(node)
    addresses = interfaces()

    def duration(seconds: float) -> str:
        sec, nsec = divmod(int(round(seconds * 1e9)), 10**9)
        return f"<sec>{sec}</sec><nanosec>{nsec}</nanosec>"

    builtin = "" if lease is None else (
        '      <builtin><discovery_config>\n'
        f'        <leaseDuration>{duration(lease)}</leaseDuration>\n'
        f'        <leaseAnnouncement>{duration(min(3.0, lease / 10.0))}</leaseAnnouncement>\n'
        '      </discovery_config></builtin>\n')
    descriptors, transports = transport_xml(addresses)
    text = ('<?xml version="1.0" encoding="UTF-8" ?>\n'
            '<dds xmlns="http://www.eprosima.com"><profiles>\n' + descriptors +
            '  <participant profile_name="hipcal_participant" is_default_profile="true">\n'
            '    <rtps>\n' + transports + builtin + '    </rtps>\n'
            '  </participant>\n</profiles></dds>\n')
    name = "default" if lease is None else f"{lease:g}s"
    if addresses:
        name += "-on-" + "_".join(addresses)
    path = os.path.join(tempfile.gettempdir(), f"hipcal-fastdds-lease-{name}-{os.getuid()}.xml")
    try:
        if not os.path.exists(path) or open(path).read() != text:
            tmp = f"{path}.{os.getpid()}"
            with open(tmp, "w") as f:
                f.write(text)
            os.replace(tmp, path)   # whole or not at all: others may read it now
    except OSError:
        return None
    return path


def transport_xml(addresses: list[str]) -> tuple[str, str]:
    """The profile's transport descriptor and the participant's transport settings that keep
    DDS on ``addresses`` (none: both empty, Fast DDS's built-in transports). One UDPv4
    transport with those addresses as its interface whitelist, and the built-in transports
    off: the shared-memory transport would carry data between processes of one machine
    beside the network (two network namespaces share /dev/shm), and the default UDPv4 one
    listens on every interface."""
    if not addresses:
        return "", ""
    listed = "".join(f"<address>{a}</address>" for a in addresses)
    descriptors = ('  <transport_descriptors><transport_descriptor>\n'
                   '    <transport_id>hipcal_udpv4</transport_id><type>UDPv4</type>\n'
                   f'    <interfaceWhiteList>{listed}</interfaceWhiteList>\n'
                   '  </transport_descriptor></transport_descriptors>\n')
    transports = ('      <userTransports><transport_id>hipcal_udpv4</transport_id>'
                  '</userTransports>\n'
                  '      <useBuiltinTransports>false</useBuiltinTransports>\n')
    return descriptors, transports


def user_domain_id() -> int | None:
    """The user's ROS_DOMAIN_ID, or None when unset or empty; ValueError when invalid."""
    value = os.environ.get(DOMAIN_VAR, "").strip()
    if not value:
        return None
    if not value.isdigit() or int(value) > MAX_DOMAIN_ID:
        raise ValueError(f"{DOMAIN_VAR}={value!r} is not a domain id (0..{MAX_DOMAIN_ID})")
    return int(value)


def domains_seen() -> set[int]:
    """ROS_DOMAIN_IDs in the start-up environment of other processes here, where readable: a
    hint only (nodes started by hand reserve nothing), used to prefer other ids."""
    seen = set()
    me = os.getpid()
    try:
        entries = list(os.scandir("/proc"))
    except OSError:
        return seen
    for entry in entries:
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            with open(f"/proc/{entry.name}/environ", "rb") as f:
                env = f.read()
        except OSError:
            continue
        for item in env.split(b"\0"):
            if item.startswith(b"ROS_DOMAIN_ID="):
                value = item[len(b"ROS_DOMAIN_ID="):]
                if value.isdigit():
                    seen.add(int(value))
    return seen


def reserve_domain_id(seed: int | None = None, avoid=None) -> int:
    """Reserve a domain id in 1..RUN_DOMAIN_IDS for the life of this process (or until
    :func:`release_domain_ids`) by binding its coordination port. Candidates start at
    ``seed`` (default: the pid); ids in ``avoid`` (default: :func:`domains_seen`) are tried
    last. RuntimeError when every id is taken."""
    from domain_coordinator import domain_id

    seed = os.getpid() if seed is None else int(seed)
    avoid = domains_seen() if avoid is None else set(avoid)
    order = [1 + (seed + k) % RUN_DOMAIN_IDS for k in range(RUN_DOMAIN_IDS)]
    candidates = iter([d for d in order if d not in avoid] + [d for d in order if d in avoid])
    stack = contextlib.ExitStack()
    try:
        value = stack.enter_context(domain_id(selector=lambda: next(candidates)))
    except RuntimeError:
        stack.close()
        raise RuntimeError(f"no free ROS domain id in 1..{RUN_DOMAIN_IDS}: every one is "
                           "reserved by another run on this machine") from None
    _reservations.append((value, stack))
    return value


def release_domain_ids() -> None:
    """Give back every id this process reserved (they are also freed when it exits)."""
    global _run_id
    while _reservations:
        _value, stack = _reservations.pop()
        stack.close()
    _run_id = None


def run_domain_id(seed: int | None = None) -> int:
    """A ROS_DOMAIN_ID of this run's own (for commands that start several processes), reserved
    once per process and kept while it lives, so that concurrent runs never see each other's
    nodes. A user-set ROS_DOMAIN_ID is kept, so that such a run can be joined from outside."""
    global _run_id
    user = user_domain_id()
    if user is not None:
        return user
    if _run_id is None:
        _run_id = reserve_domain_id(seed)
    return _run_id


_run_locks: dict[int, object] = {}


def claim_run_domain(domain_id: int) -> str | None:
    """Take the run lock of ``domain_id`` for the life of this process (an flock on a file in
    the temporary directory, free again however the process ends). Returns None when taken,
    else the pid of the run on this machine that holds it (two runs with plain topic names
    in one domain would each take the other's data and wait for the other's ends)."""
    import fcntl
    import tempfile
    if domain_id in _run_locks:
        return None
    path = os.path.join(tempfile.gettempdir(), f"hipcal-run-domain-{domain_id}.lock")
    try:
        f = open(path, "a+")
    except OSError:
        return "?"
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.seek(0)
        holder = f.read().strip() or "?"
        f.close()
        return holder
    f.seek(0)
    f.truncate()
    f.write(str(os.getpid()))
    f.flush()
    _run_locks[domain_id] = f
    return None


def child_env(domain_id: int) -> dict[str, str]:
    """Environment for a child process of a multi-process run (reprocess, launch): one BLAS
    thread per node unless the user set it, as `hipcal solve` has (the stages' matrices have
    tens of columns, where a second thread only spins against the first, and the run's
    nodes share the cores already). ValueError when HIPCAL_DDS_INTERFACES cannot be
    honoured (:func:`use_lease_profile`, :func:`check_range`)."""
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault(DISCOVERY_VAR, default_discovery(env))
    check_range(env)
    use_lease_profile(env)
    env[DOMAIN_VAR] = str(domain_id)
    return env


def unnamed_endpoint(node_namespace: str, node_name: str) -> bool:
    """True for a graph endpoint discovered before its participant's node names came (rmw
    gives _NODE_NAME_UNKNOWN_ / _NODE_NAMESPACE_UNKNOWN_ until then): not yet a node."""
    return "_UNKNOWN_" in node_namespace + node_name
