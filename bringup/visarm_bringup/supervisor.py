"""Process supervisor: one OS process per node, prefixed logs, clean shutdown.

* every child gets its own process group and dies with the supervisor
  (``PR_SET_PDEATHSIG``), so nothing is orphaned even on a hard kill;
* the Fast DDS profile ``config/fastdds.xml`` (large shared-memory segment
  for images) unless the caller set one;
* a private ``ROS_DOMAIN_ID`` per run (an exclusive lock under the temp
  folder) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the caller
  set them: runs and tests on one machine never hear each other;
* the shared memory of DDS participants that were killed is freed at start and stop
  (:mod:`visarm_ros.dds_shm`);
* a child that exits unexpectedly is named with its exit code and the rest
  are stopped (SIGINT, then SIGTERM, then SIGKILL).
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from visarm_ros import dds_shm

_PR_SET_PDEATHSIG = 1


def _child_setup() -> None:  # runs in the child before exec
    os.setsid()
    # SIGINT ignored until the node's rclpy.init installs its own handler: a stop while the
    # interpreter and the node's modules still load is then no KeyboardInterrupt traceback (the
    # supervisor's SIGTERM ends such a child silently)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    on_parent_death(signal.SIGKILL)


def on_parent_death(sig: int) -> None:
    """Have the kernel send this process ``sig`` when its parent dies (Linux; elsewhere a
    no-op): nothing a killed supervisor started outlives it."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, sig)
    except OSError:
        pass


class DomainError(RuntimeError):
    """No domain can be used for this run: one line for the user."""


#: node names of a visarm graph (another graph on the domain would command ours, and ours its)
GRAPH_NODES = ("sim_hardware", "controller", "camera_sim", "state_estimator", "marker_tracker")


def other_graph(
    env: dict, wait_s: float = 1.5, namespace: str = "", names=GRAPH_NODES
) -> list[str]:
    """Nodes of ``names`` (default: a visarm graph's) running on ``env``'s ``ROS_DOMAIN_ID`` in
    ``namespace`` (``""``: the root one; discovered for ``wait_s`` as ``env``'s nodes discover:
    its range, static peers and profile). Graphs under other namespaces do not collide."""
    import rclpy

    ctx = rclpy.Context()
    keys = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "FASTRTPS_DEFAULT_PROFILES_FILE")
    old = {k: os.environ.get(k) for k in keys}
    for k in keys:
        if k in env:
            os.environ[k] = env[k]
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        node = rclpy.create_node("visarm_domain_probe", context=ctx)
        t_end = time.monotonic() + wait_s
        found: set[str] = set()
        while time.monotonic() < t_end:
            found |= {
                n
                for n, ns in node.get_node_names_and_namespaces()
                if n in names and ns.rstrip("/") == namespace.rstrip("/")
            }
            time.sleep(0.1)
        node.destroy_node()
        return sorted(found)
    finally:
        rclpy.try_shutdown(context=ctx)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class GraphLock:
    """The claim of a running graph's nodes on an explicit ``ROS_DOMAIN_ID`` on this machine
    (held for the run; another graph asking for one of the same nodes in the same namespace is
    refused at once; the two parts of one split graph take different nodes)."""

    def __init__(self, files: list):
        self._files = files

    @classmethod
    def take(cls, domain_id: int, namespace: str = "", nodes=GRAPH_NODES) -> "GraphLock":
        folder = Path(tempfile.gettempdir()) / "visarm_domains"
        folder.mkdir(exist_ok=True)
        files = []
        for node in nodes:
            f = open(folder / f"graph-{domain_id}{namespace.replace('/', '.')}-{node}.lock", "w")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                cls(files).release()
                raise DomainError(
                    f"another visarm graph runs on ROS_DOMAIN_ID={domain_id}{_in(namespace)} on "
                    f"this machine (its {node}): its controller would command this arm and ours "
                    "its; unset ROS_DOMAIN_ID (a private domain per run), choose another or give "
                    "each graph its own --namespace"
                ) from None
            files.append(f)
        return cls(files)

    def release(self) -> None:
        for f in self._files:
            f.close()


class DomainLock:
    """Hold an exclusive lock on a free ``ROS_DOMAIN_ID`` (1..100) for this run: the one used
    least recently (its lock file's time), so a domain is used again only after every other.
    A run whose nodes were killed leaves its domain's shared-memory ports behind, with a mutex
    perhaps held by the dead (Fast DDS's participants then hang on it); they are cleaned once no
    process holds them (:mod:`visarm_ros.dds_shm`), long before the domain comes round again.
    """

    def __init__(self, preferred: int | None = None, folder: Path | None = None):
        folder = folder or Path(tempfile.gettempdir()) / "visarm_domains"
        folder.mkdir(exist_ok=True)
        ids = list(range(1, 101))
        random.Random(os.getpid() ^ time.monotonic_ns()).shuffle(ids)  # ties: never used

        def used(i: int) -> float:
            try:
                return (folder / f"{i}.lock").stat().st_mtime
            except OSError:
                return 0.0

        ids.sort(key=used)
        if preferred is not None:
            ids = [preferred] + ids
        for i in ids:
            f = open(folder / f"{i}.lock", "w")  # opening for writing marks it used now
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            self.domain_id, self._f = i, f
            return
        raise DomainError(
            "no free ROS_DOMAIN_ID in 1..100 (100 visarm runs on this machine?); "
            "set ROS_DOMAIN_ID to one of your own"
        )

    def release(self) -> None:
        self._f.close()


def _in(namespace: str) -> str:
    return f" in namespace {namespace}" if namespace else ""


def ros_environment(
    base: dict | None = None,
    check_domain: bool = False,
    domain: int | None = None,
    namespace: str = "",
    network: str = "local",
    peers: list[str] | None = None,
    nodes: list[str] | None = None,
) -> tuple[dict, DomainLock | GraphLock | None]:
    """Environment for the nodes of one run (domain, discovery range, RMW); ``domain``: this
    ``ROS_DOMAIN_ID`` (else the environment's, else a private one); ``check_domain``: with an
    explicit domain, refuse (DomainError) when another visarm graph runs there in the same
    ``namespace`` (``/arm_left``; ``""``: the root one) as one of ``nodes`` (this machine's;
    default: every graph node). ``network`` ``lan``: a graph split across the machines of a
    subnet (an explicit domain required; discovery over the subnet, and unicast to ``peers``
    where multicast does not reach)."""
    env = dict(os.environ if base is None else base)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = str(domain)
    if network == "lan":
        if "ROS_DOMAIN_ID" not in env:
            raise DomainError(
                "--network lan needs --domain N (or ROS_DOMAIN_ID), the same on every machine "
                "of the graph: a private domain is one nobody else joins"
            )
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        if peers:
            env["ROS_STATIC_PEERS"] = ";".join(peers)
    elif peers:
        raise DomainError("--peers needs --network lan")
    lock = None
    if "ROS_DOMAIN_ID" not in env:
        lock = DomainLock()
        env["ROS_DOMAIN_ID"] = str(lock.domain_id)
    elif check_domain:
        # an explicit domain: a graph lock tells for this machine (deterministic), a short
        # discovery for other machines (best effort)
        lock = GraphLock.take(int(env["ROS_DOMAIN_ID"]), namespace, nodes or GRAPH_NODES)
        # the other machine's part of this graph is no collision: the same node twice is
        others = [x for x in other_graph(env, namespace=namespace) if nodes is None or x in nodes]
        if others:
            lock.release()
            raise DomainError(
                f"another visarm graph runs on ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}"
                f"{_in(namespace)} (nodes: {', '.join(others)}): its controller would command "
                "this arm and ours its; unset ROS_DOMAIN_ID (a private domain per run), choose "
                "another or give each graph its own --namespace"
            )
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if "FASTRTPS_DEFAULT_PROFILES_FILE" not in env and "FASTDDS_DEFAULT_PROFILES_FILE" not in env:
        from visarm_core.paths import config_dir

        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(
            config_dir() / "fastdds.xml"
        )  # 1 MB images over SHM
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault(LOG_FORMAT_VAR, LOG_FORMAT)
    for k, v in {**MALLOC_ENV, **BLAS_ENV}.items():
        env.setdefault(k, v)
    return env, lock


#: glibc malloc for nodes that pass ~1 MB images: above 128 KB (the default mmap threshold, and
#: its adaptive rise is undone by heap trimming) every image buffer is a fresh mmap, paged in
#: and zeroed by the kernel, and unmapped when freed. Kept on the heap and reused, receiving a
#: 640 x 480 rgb8 image cost a bare subscriber 2.0-2.2 instead of 4.2-4.6 ms of CPU, and the
#: default 10 s lockstep run 27.4 / 27.2 instead of 31.5 / 28.6 CPU-s (two interleaved pairs,
#: the estimates the same). A process's heap may then keep up to the trim threshold unused.
MALLOC_ENV = {"MALLOC_MMAP_THRESHOLD_": str(16 << 20), "MALLOC_TRIM_THRESHOLD_": str(64 << 20)}

#: numpy's OpenBLAS on one thread in every node (read when numpy loads, before any of the node's
#: code; a node started alone gets its ``native_threads`` through OpenBLAS's own entry points
#: instead, ``node_main.limit_native_threads``). Left to itself it
#: starts a worker per core and splits the products above its size threshold (the estimator's
#: bundle adjustments) between them, on a graph whose processes already keep both cores busy:
#: the worker then spins for CPU the other nodes needed. Measured on the default 10 s lockstep
#: run, two interleaved pairs: 34.1 / 33.3 -> 31.0 / 30.1 CPU-s in all (the estimator 5.3 / 4.9
#: -> 4.3 / 4.1), the estimates and contacts the same; the 30-frame refinement alone took 0.28 s
#: of wall either way, 0.70 -> 0.28 CPU-s.
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1"}


#: what a node's log lines look like: the supervisor prefixes each with its process's name, and
#: a process several nodes share (a node set's ``process:``) names the node that spoke too
LOG_FORMAT_VAR = "RCUTILS_CONSOLE_OUTPUT_FORMAT"
LOG_FORMAT, SHARED_LOG_FORMAT = "[{severity}] {message}", "[{severity}] [{name}] {message}"


def process_cpu_s(pid: int) -> float | None:
    """User + system CPU time [s] of a process so far (Linux ``/proc``; an exited child reads
    until it is reaped), None when it cannot be read."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()  # after "pid (comm)": state is first
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


@dataclass
class Child:
    name: str
    cmd: list[str]
    proc: subprocess.Popen | None = None
    expected_exit: bool = False
    thread: threading.Thread | None = field(default=None, repr=False)
    cpu_s: float = 0.0  # CPU time [s] last read while it ran


class Supervisor:
    """Start, watch and stop a set of node processes.

    Args:
        env: environment for every child.
        log: where prefixed log lines go (default stdout).
        quiet: only warnings/errors and lines of ``always_show`` nodes.
    """

    def __init__(self, env: dict, log=None, quiet: bool = False, log_file: Path | None = None):
        self.env, self.out, self.quiet = env, log or sys.stdout, quiet
        self.children: list[Child] = []
        self._lock = threading.Lock()
        self._log_file = open(log_file, "a") if log_file else None
        self.failed: list[tuple[str, int]] = []
        self._cpu_read = 0.0
        self.clean_shm()

    def clean_shm(self) -> None:
        """Free the shared memory of DDS participants that were killed (by this supervisor's
        last resort or anything else): left alone, it fills the machine's RAM."""
        cleaned = dds_shm.clean_stale()
        if cleaned.segments and not self.quiet:
            print(f"[supervisor] {cleaned.summary()}", file=self.out, flush=True)

    def sample_cpu(self, every_s: float = 0.25) -> None:
        """Read every running child's CPU time (at most every ``every_s`` [s]; the watch loops
        call it, so a child's figure is at most that old when it exits)."""
        now = time.monotonic()
        if now - self._cpu_read < every_s:
            return
        self._cpu_read = now
        for c in self.children:
            if c.proc.returncode is None:
                v = process_cpu_s(c.proc.pid)
                c.cpu_s = max(c.cpu_s, v or 0.0)

    def cpu_seconds(self) -> dict[str, float]:
        """CPU time [s] each child used (start-up included), as last read."""
        return {c.name: round(c.cpu_s, 2) for c in self.children}

    def start(self, name: str, cmd: list[str], env: dict | None = None) -> Child:
        """Start one child (``env``: variables set for it alone); its output is printed as
        ``[name] line``."""
        c = Child(name, cmd)
        c.proc = subprocess.Popen(
            cmd,
            env={**self.env, **env} if env else self.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            preexec_fn=_child_setup,
            text=True,
            bufsize=1,
        )
        c.thread = threading.Thread(target=self._pump, args=(c,), daemon=True)
        c.thread.start()
        self.children.append(c)
        return c

    def _pump(self, c: Child) -> None:
        width = max(len(x.name) for x in self.children) if self.children else len(c.name)
        for line in c.proc.stdout:
            line = line.rstrip("\n")
            with self._lock:
                if self._log_file:
                    self._log_file.write(f"[{c.name}] {line}\n")
                    self._log_file.flush()
                if not self.quiet or any(
                    w in line
                    for w in (
                        "[WARN]",
                        "[ERROR]",
                        "[FATAL]",
                        "error:",
                        "Traceback",
                        "progress:",
                        "scenario done",
                        "Foxglove WebSocket on",  # the live view's address, to open
                    )
                ):
                    print(f"[{c.name:<{max(width, 12)}}] {line}", file=self.out, flush=True)

    def poll(self) -> Child | None:
        """The first child that has exited, or None."""
        self.sample_cpu()
        for c in self.children:
            if c.proc.poll() is not None:
                return c
        return None

    def wait_for_exit(
        self, name: str, timeout: float | None = None, stop: threading.Event | None = None
    ) -> int | None:
        """Watch until ``name`` exits (returns its code) or another child dies (returns None)."""
        t_end = None if timeout is None else time.monotonic() + timeout
        target = next(c for c in self.children if c.name == name)
        while True:
            self.sample_cpu()
            if target.proc.poll() is not None:
                return target.proc.returncode
            for c in self.children:
                if c is not target and c.proc.poll() is not None:
                    self.failed.append((c.name, c.proc.returncode))
                    return None
            if (t_end is not None and time.monotonic() > t_end) or (
                stop is not None and stop.is_set()
            ):
                return None
            time.sleep(0.05)

    def wait_any(self, stop: threading.Event) -> Child | None:
        """Block until a child exits or ``stop`` is set; returns the dead child."""
        while not stop.is_set():
            c = self.poll()
            if c is not None:
                self.failed.append((c.name, c.proc.returncode))
                return c
            stop.wait(0.1)
        return None

    def dump_stacks(self, children: list | None = None) -> None:
        """Every thread's stack of the running ``children`` (default all) into their logs
        (faulthandler on SIGUSR1, no GIL needed: it answers even when Python is blocked)."""
        for c in self.children if children is None else children:
            if c.proc.poll() is None:
                try:
                    os.kill(c.proc.pid, signal.SIGUSR1)
                except ProcessLookupError:
                    pass
        time.sleep(0.5)

    def stop_all(
        self, grace_s: float = 5.0, last: tuple[str, ...] = ("recorder",)
    ) -> dict[str, int]:
        """SIGINT every running child, then SIGTERM, then SIGKILL; return exit codes.

        The children named in ``last`` (the recorder) are stopped only once the others have
        exited, so the messages those publish on their way out are still recorded.
        """
        self.sample_cpu(every_s=0.0)
        for group in (
            [c for c in self.children if c.name not in last],
            [c for c in self.children if c.name in last],
        ):
            self._stop(group, grace_s)
        for c in self.children:
            if c.thread:
                c.thread.join(timeout=2.0)
        if self._log_file:
            self._log_file.close()
            self._log_file = None
        self.clean_shm()
        return {c.name: c.proc.returncode for c in self.children}

    def _stop(self, children: list, grace_s: float) -> None:
        for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            alive = [c for c in children if c.proc.poll() is None]
            if not alive:
                break
            if sig == signal.SIGKILL:
                self.dump_stacks(alive)
            for c in alive:
                try:
                    os.killpg(c.proc.pid, sig)
                except ProcessLookupError:
                    pass
            t_end = time.monotonic() + wait
            while time.monotonic() < t_end and any(c.proc.poll() is None for c in alive):
                time.sleep(0.05)
            if sig != signal.SIGINT:
                for c in alive:
                    if c.proc.poll() is not None:
                        print(
                            f"[supervisor] {c.name} did not stop on SIGINT; sent {sig.name}",
                            file=self.out,
                        )
