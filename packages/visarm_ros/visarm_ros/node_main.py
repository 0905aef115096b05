"""The one ``main()`` every visarm node uses.

Spins the node until Ctrl-C, an external shutdown, or the node's own
``finished`` future (sim_hardware completes it at the end of a scenario).
A configuration error (bad scenario, bad parameter) is printed as one line
naming the problem and exits with status 2 — no traceback wall.
"""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from visarm_core.scenario import ScenarioError


class ConfigError(ValueError):
    """A node's parameters are invalid (message names the parameter)."""


def log_at(logger, level: str, text: str) -> None:
    """Log ``text`` at ``level`` (error|warn|info). One call site per severity: rclpy refuses a
    call site whose severity changes between calls ("Logger severity cannot be changed")."""
    if level == "error":
        logger.error(text)
    elif level == "warn":
        logger.warning(text)
    else:
        logger.info(text)


def print_cpu_summary(label: str, cpu, unit: str = "frames") -> None:
    """One line of a node's :class:`visarm_core.frame_cpu.FrameCpu` statistics at shutdown
    (printed: the ROS logger may be gone)."""
    if cpu.callback_ms:
        print(f"[INFO] {cpu.summary(label, unit)}")


# what each native library reads its worker-thread count from (Mesa's llvmpipe renderer reads
# it when the GL context is made; OpenCV when it loads, else set at once below)
NATIVE_THREAD_VARS = ("LP_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")


def limit_native_threads(n: int) -> None:
    """Let this process's native libraries (OpenCV, Mesa's llvmpipe, the OpenBLAS of numpy and
    of scipy) use at most ``n`` worker threads; ``n`` = 0 leaves their defaults (one per core).
    Every node of a graph already keeps a core busy, so a library's extra threads add CPU more
    than they save time: measured here, ArUco detection with OpenCV's 2 threads took 4.9 ms of
    CPU a frame for 2.5 ms of wall, with 1 thread 3.4 ms for 3.4 ms; an llvmpipe render 37.5 ms
    of CPU for 30.7 ms of wall, with 1 thread 32.0 for 32.2 (OpenBLAS: the supervisor's
    ``BLAS_ENV``; this reaches a node started without the supervisor too)."""
    if n <= 0:
        return
    import os

    for var in NATIVE_THREAD_VARS:
        os.environ[var] = str(n)
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(n)
    for set_threads, _ in _openblas_calls():
        set_threads(n)


#: ``(set, get)`` thread-count entry points by the names OpenBLAS builds give them: numpy's and
#: scipy's wheels bundle theirs with a prefix, the 64-bit-integer one with a suffix
_OPENBLAS_NAMES = [
    (f"{p}_set_num_threads{x}", f"{p}_get_num_threads{x}")
    for p in ("scipy_openblas", "openblas")
    for x in ("64_", "")
]


def openblas_threads() -> list[int]:
    """The thread count of every OpenBLAS loaded in this process (numpy and scipy each bundle
    one)."""
    return [int(get()) for _, get in _openblas_calls()]


def _openblas_calls() -> list[tuple]:
    """``(set_num_threads, get_num_threads)`` of every OpenBLAS loaded in this process. Its
    thread count is read from ``OPENBLAS_NUM_THREADS`` when numpy loads, before a node's
    parameters exist."""
    import ctypes

    try:
        with open("/proc/self/maps") as f:
            paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln.rsplit("/", 1)[-1]})
    except OSError:  # not Linux: the environment variable alone
        return []
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for set_name, get_name in _OPENBLAS_NAMES:
            set_, get = getattr(lib, set_name, None), getattr(lib, get_name, None)
            if set_ is not None and get is not None:
                set_.argtypes, set_.restype, get.restype = [ctypes.c_int], None, ctypes.c_int
                out.append((set_, get))
                break
    return out


TEARDOWN_S = 4.0  # [s] the DDS teardown gets this long before the kernel ends the process


def _teardown_watchdog() -> None:
    """Guarantee the process ends once its work is done, even if the middleware's teardown blocks.

    A Python timer cannot do it: the observed hang (rare, in the Fast DDS participant's
    destruction) holds the GIL. Both guards here need no GIL: faulthandler's C thread prints
    every thread's stack (the diagnosis lands in the node's log), then SIGALRM's default action
    ends the process; the supervisor reports that exit (-SIGALRM) as a teardown hang of a node
    whose work was complete.
    """
    import faulthandler
    import signal

    faulthandler.dump_traceback_later(TEARDOWN_S - 0.5, exit=False)
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(int(TEARDOWN_S))


def _drain(node: Node, timeout_s: float = 1.0) -> None:
    """Let reliable publishers deliver what they published last (their writer must outlive it)."""
    from rclpy.duration import Duration

    try:
        for pub in list(node.publishers):
            pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
    except Exception:  # noqa: BLE001 - a context already shut down: nothing left to deliver
        pass


def _quiet_half_built_executor(hook):
    """``sys.unraisablehook`` that drops what rclpy's ``Executor.__del__`` raises for an executor
    whose ``__init__`` a Ctrl-C cut short (``AttributeError: ... '_sigint_gc'``, printed as a
    traceback while the node stops quietly); anything else goes to ``hook``."""

    def quiet(u) -> None:
        if isinstance(u.exc_value, AttributeError) and "Executor.__del__" in repr(u.object):
            return
        hook(u)

    return quiet


def _profiler():
    """A started ``cProfile.Profile`` when ``VISARM_PROFILE_DIR`` names a folder (where each
    node writes ``<node>.prof`` as it stops: what a speed-up starts from), else None."""
    import os

    if not os.environ.get("VISARM_PROFILE_DIR"):
        return None
    import cProfile
    import time

    prof = cProfile.Profile(time.process_time)  # CPU, not wall: where the CPU goes
    prof.enable()
    return prof


def _write_profile(prof, node: Node | None) -> None:
    import os
    from pathlib import Path

    prof.disable()
    folder = Path(os.environ["VISARM_PROFILE_DIR"])
    folder.mkdir(parents=True, exist_ok=True)
    prof.dump_stats(folder / f"{node.get_name() if node else os.getpid()}.prof")


def make_executor(coalesce_s: float = 0.0):
    """The executor a node spins in: :class:`visarm_ros.executor.LeanExecutor` (rclpy's own
    single-threaded executor with ``VISARM_EXECUTOR=rclpy``, to compare); ``coalesce_s``:
    the LeanExecutor's."""
    import os

    if os.environ.get("VISARM_EXECUTOR") == "rclpy":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    from .executor import LeanExecutor

    return LeanExecutor(coalesce_s=coalesce_s)


def run(make_node: Callable[[], Node], argv: list[str] | None = None) -> int:
    """Create the node with ``make_node`` and spin it; return the exit code."""
    return run_nodes([make_node], argv)


def run_nodes(makers: list[Callable[[], Node]], argv: list[str] | None = None) -> int:
    """Create a node with each of ``makers`` and spin them in one executor (one process, as a
    ROS 2 component container holds several); return the exit code. The process ends when a
    node's own ``finished`` future completes (sim_hardware's at the end of a scenario), on
    Ctrl-C or an external shutdown; every node is then closed, in order."""
    import faulthandler
    import signal

    prof = _profiler()
    sys.unraisablehook = _quiet_half_built_executor(sys.unraisablehook)

    faulthandler.register(
        signal.SIGUSR1, all_threads=True
    )  # the supervisor asks for stacks before SIGKILL
    nodes: list[Node] = []
    code = 0
    rclpy.init(
        args=argv if argv is not None else sys.argv
    )  # Jazzy's init is not a context manager
    try:
        try:
            for make_node in makers:
                nodes.append(make_node())
        except (ScenarioError, ConfigError, FileNotFoundError) as e:
            print(f"error: {e}", file=sys.stderr)
            code = 2
            return code
        except Exception:
            if not rclpy.ok():  # Ctrl-C while the node was being built: a quiet stop
                return code
            raise
        # nodes that may wait for their messages (``coalesce_s``) do so only in a process of
        # their own kind: one that must answer at once keeps every node of its process prompt
        executor = make_executor(min(getattr(n, "coalesce_s", 0.0) for n in nodes))
        for node in nodes:
            executor.add_node(node)
        finished = next(
            (f for f in (getattr(n, "finished", None) for n in nodes) if f is not None), None
        )
        if finished is not None:
            executor.spin_until_future_complete(finished)
            code = int(finished.result() or 0) if finished.done() else 0
            return code
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # a callback ran into the shutdown (Ctrl-C, the supervisor's stop): a quiet stop
    finally:
        for node in nodes:
            close = getattr(node, "close", None)
            if close:
                # The node's own results (a bag's summary, CPU statistics) are written here.
                close()
        if prof is not None:
            _write_profile(prof, nodes[0] if nodes else None)
        for node in nodes:
            _drain(node)
        sys.stdout.flush()
        if nodes:
            _teardown_watchdog()  # from here on only the middleware's teardown is left
        for node in nodes:
            node.destroy_node()  # releases the DDS participant's shared-memory segments
        rclpy.try_shutdown()
    return code
