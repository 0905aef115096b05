"""What ``visarm run`` and ``visarm up`` share: the node set, each node's parameters, starting
the processes, the stop signal and how a node's exit is judged."""

from __future__ import annotations

import re
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from visarm_core.authority import write_key
from visarm_core.files import FileError, read_yaml
from visarm_core.scenario import Scenario, dump_scenario, sim_only_settings

from .errors import UsageError
from .params import load_params, node_params, write_params
from .supervisor import (
    LOG_FORMAT,
    LOG_FORMAT_VAR,
    SHARED_LOG_FORMAT,
    Supervisor,
    on_parent_death,
    ros_environment,
)

NODESETS = Path(__file__).parent / "nodesets"


KEYED = ("sim_hardware", "controller", "arm_bridge")  # who signs or checks the arm's commands


def add_graph_arguments(p) -> None:
    """The arguments ``visarm up`` and ``visarm run`` share: where the graph lives on DDS."""
    p.add_argument(
        "--namespace",
        metavar="NS",
        default="",
        help="the graph's ROS namespace (every topic /NS/...): graphs under different "
        "namespaces share a domain without crosstalk",
    )
    p.add_argument(
        "--domain",
        type=int,
        metavar="N",
        help="ROS_DOMAIN_ID to run on (default: ROS_DOMAIN_ID if set, else a private one)",
    )
    p.add_argument(
        "--network",
        choices=("local", "lan"),
        default="local",
        help="local: this machine only (default); lan: a graph split across machines of one "
        "subnet (needs --domain, the same on every machine)",
    )
    p.add_argument(
        "--key",
        metavar="FILE",
        help="the graph's command key file (created, owner-only, if missing): a graph split "
        "across machines needs the same file on each (default: a new key per run)",
    )
    p.add_argument(
        "--peers",
        metavar="HOST,...",
        help="with --network lan: the other machines' addresses, where multicast discovery "
        "does not reach (ROS_STATIC_PEERS)",
    )


def graph_options(a, nodeset: list[dict], nodes: list[dict]) -> dict:
    """:func:`prepare`'s arguments from :func:`add_graph_arguments`' (``a``) for the machine
    running ``nodes`` of ``nodeset``."""
    return dict(
        namespace=a.namespace,
        domain=a.domain,
        graph=graph_of(nodeset, nodes),
        network=a.network,
        peers=a.peers,
        key_file=a.key,
    )


def local_nodes(nodes: list[dict], spec: str | None, record: bool) -> list[dict]:
    """This machine's part of the node set: ``--nodes`` (``spec``, comma-separated; the
    recorder joins it with ``--record``), else every node (the recorder only with ``record``).
    UsageError naming an unknown node."""
    if not spec:
        return [n for n in nodes if n["name"] != "recorder" or record]
    want = [x.strip() for x in spec.split(",") if x.strip()]
    known = [n["name"] for n in nodes]
    unknown = [w for w in want if w not in known]
    if unknown:
        raise UsageError(f"unknown node(s) {unknown} (node set has: {', '.join(known)})")
    if record and "recorder" in known and "recorder" not in want:
        want.append("recorder")  # --record is honoured with --nodes
    return [n for n in nodes if n["name"] in want]


def graph_of(nodes: list[dict], local: list[dict]) -> list[dict]:
    """The whole graph of a bring-up whose machine runs ``local``: every node of the node set
    (another machine runs the rest), the recorder only where this machine records."""
    names = {n["name"] for n in local}
    return [n for n in nodes if n["name"] != "recorder" or n["name"] in names]


_NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


def namespace_of(text: str) -> str:
    """A ``--namespace`` as ROS takes it (``arm_left`` or ``/arm_left``: ``/arm_left``; ``""``:
    the root namespace); UsageError for a name ROS would refuse."""
    if not text or text == "/":
        return ""
    ns = "/" + text.strip("/")
    if not _NAMESPACE.fullmatch(ns):
        raise UsageError(
            f"--namespace '{text}' is not a ROS namespace (names of letters, digits and _, not "
            "starting with a digit, separated by /)"
        )
    return ns


def nodeset_path(name_or_file: str | None) -> Path:
    """A shipped node set's file (``default``, ``hardware``, ``hardware_sim``) or the file
    given."""
    if not name_or_file:
        return NODESETS / "default.yaml"
    shipped = NODESETS / f"{name_or_file}.yaml"
    if "/" not in name_or_file and not name_or_file.endswith(".yaml"):
        if not shipped.is_file():
            names = ", ".join(sorted(x.stem for x in NODESETS.glob("*.yaml")))
            raise UsageError(f"no node set '{name_or_file}' (shipped: {names}; or give a file)")
        return shipped
    return Path(name_or_file)


def load_nodeset(path: Path, lockstep: bool = False) -> list[dict]:
    """Nodes of a node-set YAML (``nodes: [{name, module, lockstep, sim_time, params,
    process, lockstep_process}]``; ``params``: parameters of that node in this node set, under
    the params file's; ``process``: nodes naming the same one run in one OS process, see
    :func:`processes`; ``lockstep_process``: the node's process instead in a ``lockstep`` run,
    where the protocol orders the work anyway and fewer processes cost less)."""
    try:
        d = read_yaml(path, "node-set file") or {}
    except FileError as e:
        raise UsageError(str(e)) from None
    if not isinstance(d, dict):
        raise UsageError(f"{path}: expected 'nodes:' with a list of nodes")
    nodes = d.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise UsageError(f"{path}: expected 'nodes:' with a list of nodes")
    for i, n in enumerate(nodes):
        if not isinstance(n, dict) or not {"name", "module"} <= set(n):
            raise UsageError(f"{path}: nodes[{i}]: needs 'name' and 'module'")
        unknown = set(n) - {"name", "module", "lockstep", "sim_time", "params", *_PROCESS_KEYS}
        if unknown:
            raise UsageError(f"{path}: nodes[{i}]: unknown key(s) {sorted(unknown)}")
        if not isinstance(n.get("params", {}), dict):
            raise UsageError(f"{path}: nodes[{i}].params: expected a mapping")
        for key in _PROCESS_KEYS:
            proc = n.get(key, n["name"])
            if not isinstance(proc, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", proc):
                raise UsageError(f"{path}: nodes[{i}].{key}: expected a name, got {proc!r}")
    names = [n["name"] for n in nodes]
    for n in nodes:
        for key in _PROCESS_KEYS:
            proc = n.get(key)
            if proc is not None and proc != n["name"] and proc in names:
                raise UsageError(
                    f"{path}: node '{n['name']}': {key} '{proc}' is the name of another node"
                )
    return [
        {k: v for k, v in n.items() if k != "lockstep_process"}
        | ({"process": n["lockstep_process"]} if lockstep and "lockstep_process" in n else {})
        for n in nodes
    ]


_PROCESS_KEYS = ("process", "lockstep_process")


def processes(nodes: list[dict]) -> list[tuple[str, list[dict]]]:
    """The OS processes of ``nodes``: ``(name, its nodes)`` in the order their first node
    appears. A node without ``process:`` has one of its own, named after it; the nodes naming
    the same ``process:`` share one (``visarm_ros.container``: one executor, messages between
    them stay in the process). With ``--nodes``, a machine groups the part it runs; a group
    left with one node there is that node's own process, named after it."""
    out: dict[str, list[dict]] = {}
    for n in nodes:
        out.setdefault(n.get("process", n["name"]), []).append(n)
    return [(ms[0]["name"] if len(ms) == 1 else p, ms) for p, ms in out.items()]


def stopped_last(nodes: list[dict]) -> tuple[str, ...]:
    """The processes the supervisor stops once the others have exited: the recorder's (it
    records what the others publish on their way out)."""
    return tuple(p for p, ms in processes(nodes) if any(m["name"] == "recorder" for m in ms))


def process_of(nodes: list[dict], name: str) -> str:
    """The name of the process that runs node ``name``."""
    return next(p for p, members in processes(nodes) if name in [m["name"] for m in members])


def _node_params(base_params: dict, n: dict) -> dict:
    """A node's parameters: the node set's for it, then the params file's (which win)."""
    return {**n.get("params", {}), **node_params(base_params, n["name"])}


def simulated_clock(nodes: list[dict], base_params: dict) -> bool:
    """Whether the run's clock is the simulator's (sim_hardware in its ``visarm`` mode), not a
    real arm's (no simulator, or sim_hardware as a ros2_control driver's stand-in)."""
    sim = [n for n in nodes if n["name"] == "sim_hardware"]
    return bool(sim) and (
        _node_params(base_params, sim[0]).get("command_interface", "visarm") == "visarm"
    )


def plan(
    nodes: list[dict],
    scenario_path: Path,
    base_params: dict,
    lockstep: bool,
    end_action: str,
    bag: Path | None,
    images: bool,
    local: list[str] | None = None,
    key_file: str | None = None,
    tf: bool = True,
) -> dict:
    """Per-node parameters of one bring-up of the graph ``nodes``, of which this machine runs
    ``local`` (names; default: all). The simulator waits for every participant of the graph,
    wherever it runs. ``key_file``: the graph's command key (``--key``); ``tf``: the bag gets
    each arm's /tf."""
    names = [n["name"] for n in nodes]
    local = names if local is None else list(local)
    sim_clock = simulated_clock(nodes, base_params)
    if lockstep and not sim_clock:
        raise UsageError(
            "lockstep needs the simulator as the clock (sim_hardware, command_interface visarm);"
            " this node set runs on a real arm's clock: run it in real time (visarm up)"
        )
    participants = [n["name"] for n in nodes if n.get("lockstep") and lockstep]
    # in real time the simulator still waits for them (and the recorder) at the start only: a
    # camera that renders its first frame after the home hold leaves the estimator uncalibrated
    starters = [n["name"] for n in nodes if n.get("lockstep") or n["name"] == "recorder"]
    params = {}
    # who may move the arm: a key only the controller and the arm's node get (a file of the run
    # directory, owner-only), unless the params file names one (two machines, one graph)
    given = {node_params(base_params, x).get("command_key_file") for x in KEYED}
    if key_file and not Path(key_file).exists():
        write_key(key_file)  # --key: the first machine makes it, the others get a copy
    key_file = key_file or next((k for k in given if k), None)
    keyed = {x for x in KEYED if x in names}
    if key_file is None and keyed & set(local) and keyed - set(local):
        print(
            f"warning: the graph is split ({', '.join(sorted(keyed - set(local)))} runs "
            "elsewhere) with no shared command key: the arm will refuse every command; give "
            "each part --key FILE (the same file: created here if missing, copy it)",
            file=sys.stderr,
            flush=True,
        )
    if key_file is None:
        key_file = str(Path(scenario_path).parent / "command.key")
        write_key(key_file)
    split = set(local) != set(names)
    for n in nodes:
        if n["name"] not in local:
            continue
        p = _node_params(base_params, n)
        if n["name"] in KEYED:
            p.setdefault("command_key_file", key_file)
        p["scenario"] = str(scenario_path)
        # outside lockstep the nodes with a clock of their own (controller, explorer) follow
        # the simulator's /clock; on a real arm everything is on the wall clock
        own_clock = n["name"] in ("controller", "constraint_explorer")
        p["use_sim_time"] = bool(n.get("sim_time", False)) or (
            own_clock and sim_clock and not lockstep
        )
        if n["name"] == "sim_hardware" and sim_clock:
            p.update(
                lockstep=lockstep,
                end_action=end_action,
                participants=participants or [""],
                observers=(
                    [x for x in ("recorder",) if x in names]
                    if lockstep
                    else [x for x in starters if x != "sim_hardware"]
                )
                or [""],
            )
        elif n["name"] == "sim_hardware":
            p.update(lockstep=False, end_action=end_action)
        elif n["name"] == "controller":
            p.update(lockstep=n["name"] in participants, explorer="constraint_explorer" in names)
        elif (
            n["name"] == "recorder"
        ):  # the bag keeps the run's parameters (params.yaml beside the scenario)
            p.update(
                path=str(bag),
                # a split graph records images only beside its tracker: only marker corners
                # cross the network
                images=images and (not split or "marker_tracker" in local),
                tf=tf,
                params_file=str(Path(scenario_path).parent / "params.yaml"),
            )
            if sim_clock:  # a simulated run: log times in sim time
                p.setdefault("log_time", "sim")
        else:
            p["lockstep"] = n["name"] in participants
        params[n["name"]] = p
    return params


def start_nodes(
    sup: Supervisor, nodes: list[dict], params_file: Path, namespace: str = ""
) -> None:
    """Start every node of ``nodes`` (in ``namespace``, ``/arm_left``; ``""``: the root one),
    one process per :func:`processes` entry (the supervisor's child of that name)."""
    for proc, members in processes(nodes):
        env = None
        if len(members) == 1:
            n = members[0]
            cmd = [sys.executable, "-m", n["module"], "--ros-args", "-r", f"__node:={n['name']}"]
        else:  # a node keeps its own name in a shared process (the container checks it)
            cmd = [sys.executable, "-m", "visarm_ros.container", *(m["module"] for m in members)]
            cmd += ["--names", ",".join(m["name"] for m in members), "--ros-args"]
            if sup.env.get(LOG_FORMAT_VAR) == LOG_FORMAT:  # not a format the user chose
                env = {LOG_FORMAT_VAR: SHARED_LOG_FORMAT}
        if namespace:
            cmd += ["-r", f"__ns:={namespace}"]
        sup.start(proc, cmd + ["--params-file", str(params_file)], env)


def teardown_hang(name: str, code: int, members: list[str] | None = None) -> bool:
    """Did ``name`` hang only after its work was done? -SIGALRM: its teardown watchdog ended it
    (armed once its outputs are written, see visarm_ros.node_main) — any node. -SIGKILL while
    the supervisor stopped a *completed* run: a pipeline node that ignored SIGINT and SIGTERM;
    its outputs were already recorded (not the recorder: its bag would be incomplete; not the
    simulator: it ends by itself)."""
    if code == -signal.SIGALRM:
        return True
    return not {"recorder", "sim_hardware"} & set(members or [name]) and code == -signal.SIGKILL


def describe(nodes: list[dict], proc: str) -> str:
    """How a message names process ``proc``: ``node 'controller'``, or for a shared process
    ``process 'sim' (nodes sim_hardware, controller)``."""
    members = dict(processes(nodes)).get(proc, [])
    if len(members) == 1 and members[0]["name"] == proc:
        return f"node '{proc}'"
    return f"process '{proc}' (nodes {', '.join(m['name'] for m in members)})"


@dataclass
class Prepared:
    """A bring-up's files (run directory, resolved scenario, per-node parameters, bag) and its
    ROS environment (``lock``: the claimed domain id, released at the end)."""

    run_dir: Path
    scenario_file: Path
    params_file: Path
    bag: Path
    env: dict
    lock: object
    namespace: str = ""
    remote: tuple = ()  # the graph's nodes another machine runs (--nodes)

    def supervise(self, banner: str, quiet: bool, tail: str = ""):
        """Print the bring-up's first line (``banner``, its domain id, its log folder and
        ``tail``), install the Ctrl-C stop and return ``(stop event, Supervisor)`` (node logs in
        ``nodes.log`` of the run directory)."""
        from .interrupt import install_signal_stop

        where = f", namespace {self.namespace}" if self.namespace else ""
        print(
            f"{banner}, ROS_DOMAIN_ID={self.env['ROS_DOMAIN_ID']}{where}, logs in {self.run_dir}"
            f"{tail}",
            flush=True,
        )
        stop = install_signal_stop()
        if self.remote:
            self._watch_remote()
        return stop, Supervisor(self.env, quiet=quiet, log_file=self.run_dir / "nodes.log")

    def _watch_remote(self, after_s: float = 20.0) -> None:
        """A split graph that cannot meet its other part must not wait in silence: say where
        the rest must run, and warn once when it is still not heard ``after_s`` [s] in."""
        import threading

        from .supervisor import other_graph

        domain = self.env["ROS_DOMAIN_ID"]
        lan = self.env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "SUBNET"
        print(
            f"the rest of the graph ({', '.join(self.remote)}) runs elsewhere: "
            + (
                f"start it on the other machine(s) with --network lan --domain {domain}, the same "
                "--key file" + (f" and --namespace {self.namespace}" if self.namespace else "")
                if lan
                else f"on this machine with --domain {domain} (other machines: --network lan)"
            ),
            flush=True,
        )

        def watch() -> None:
            time.sleep(after_s)
            try:
                found = other_graph(self.env, 3.0, self.namespace, self.remote)
            except Exception:  # a probe that cannot start says nothing rather than stop a run
                return
            missing = [n for n in self.remote if n not in found]
            if missing:
                print(
                    f"warning: after {after_s:g} s, no sign of {', '.join(missing)} on "
                    f"ROS_DOMAIN_ID={domain}: not started, another --domain or --namespace, "
                    + (
                        "or discovery blocked (a firewall; multicast not routed: --peers HOST)"
                        if lan
                        else "or on another machine (--network lan on every machine)"
                    ),
                    file=sys.stderr,
                    flush=True,
                )

        threading.Thread(target=watch, daemon=True, name="remote-watch").start()


def prepare(
    verb: str,
    scenario: Scenario,
    nodes: list[dict],
    params_path: str | None,
    record: str | None,
    lockstep: bool,
    end_action: str,
    images: bool,
    overrides: dict | None = None,
    real_arm: bool = False,
    namespace: str = "",
    domain: int | None = None,
    graph: list[dict] | None = None,
    network: str = "local",
    peers: str | None = None,
    key_file: str | None = None,
) -> Prepared:
    """Write the run's scenario and parameters (``overrides``: ``{node: {param: value}}`` over
    the params file) to a new run directory and claim a ROS domain (``domain``, else the
    environment's, else a private one) for the graph in ``namespace`` (a ``--namespace``).
    ``real_arm``: the node set has no simulator (a hardware run): a scenario with
    simulation-only settings is refused. ``graph``: the whole graph when ``nodes`` is this
    machine's part of it (``--nodes``); ``network``/``peers``/``key_file``: ``--network``,
    ``--peers``, ``--key``."""
    namespace = namespace_of(namespace)
    graph = nodes if graph is None else graph
    if real_arm:
        sim_only = sim_only_settings(scenario)
        if sim_only:
            raise UsageError(
                f"scenario '{scenario.name}' sets what only a simulation has ("
                + "; ".join(sim_only)
                + "): a run on a real arm refuses it (remove them, or use a node set with "
                "sim_hardware)"
            )
    run_dir = Path(tempfile.mkdtemp(prefix=f"visarm_{verb}_{scenario.name}_"))
    scen_file = run_dir / "scenario.yaml"
    dump_scenario(scenario, scen_file)
    bag = Path(record).resolve() if record else run_dir / f"{verb}.mcap"
    params = plan(
        graph,
        scen_file,
        load_params(Path(params_path) if params_path else None),
        lockstep=lockstep,
        end_action=end_action,
        bag=bag,
        images=images,
        tf=bool(record),  # a bag asked for; the run's own (its metrics) needs no /tf
        local=[n["name"] for n in nodes],
        key_file=str(Path(key_file).resolve()) if key_file else None,
    )
    for node, values in (overrides or {}).items():
        params.setdefault(node, {}).update(values)
    params_file = run_dir / "params.yaml"
    write_params(params, params_file, namespace)
    env, lock = ros_environment(
        check_domain=True,
        domain=domain,
        namespace=namespace,
        network=network,
        peers=[x.strip() for x in (peers or "").split(",") if x.strip()],
        nodes=[n["name"] for n in nodes],
    )
    local = {n["name"] for n in nodes}
    remote = tuple(n["name"] for n in graph if n["name"] not in local)
    return Prepared(run_dir, scen_file, params_file, bag, env, lock, namespace, remote)


def _stop_with_parent() -> None:  # runs in the child before exec
    """The run is interrupted (it stops its nodes) when the tool that started it dies: a killed
    bench leaves no run behind, writing where the next one will."""
    on_parent_death(signal.SIGINT)


def record_run(
    scenario: Path,
    bag: Path,
    metrics: Path | None = None,
    seed: int | None = None,
    duration_s: float | None = None,
    params: Path | None = None,
    timeout_s: float | None = None,
) -> str:
    """One ``visarm run`` of ``scenario`` in a child process, recorded to ``bag`` without images,
    quiet (``metrics``: where its metrics JSON goes; ``params``: a node parameter file); what
    tools built on runs (the benches, ``visarm contact calibrate``) call. Returns its output;
    RuntimeError with the end of it when the run fails."""
    import subprocess

    cmd = [sys.executable, "-m", "visarm_bringup", "run", str(scenario), "--record", str(bag)]
    cmd += ["--no-images", "--quiet"]
    for flag, value in (
        ("--metrics", metrics),
        ("--seed", seed),
        ("--duration", duration_s),
        ("--params", params),
        ("--timeout", timeout_s),
    ):
        if value is not None:
            cmd += [flag, str(value)]
    r = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_stop_with_parent)
    if r.returncode != 0:
        raise RuntimeError(
            f"visarm run {Path(scenario).name} failed (exit {r.returncode}):\n"
            f"{r.stdout[-2000:]}{r.stderr[-2000:]}"
        )
    return r.stdout
