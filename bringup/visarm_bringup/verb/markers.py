"""``visarm markers suggest | check | print`` — marker layouts for any camera placement.

visarm markers suggest ROBOT --scenario S.yaml --count N --out L.yaml
[--cameras scenario|shell]
visarm markers check L.yaml --scenario S.yaml [--cameras scenario|shell] [--png-dir DIR]
visarm markers print L.yaml --out plates.pdf
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from ..errors import UsageError


def add_parser(sub) -> None:
    m = sub.add_parser("markers", help="marker layouts: suggest, check, print")
    msub = m.add_subparsers(dest="markers_cmd", required=True)
    s = msub.add_parser(
        "suggest", help="choose N plates that minimise the worst joint's predicted error"
    )
    s.add_argument("robot", help="a shipped robot name or a robot file")
    s.add_argument(
        "--scenario",
        help="scenario whose cameras, reference and environment to serve "
        "(default: the robot at home, random poses, --cameras "
        "shell)",
    )
    s.add_argument("--count", type=int, default=16, help="plates to choose (default 16)")
    s.add_argument("--out", required=True, metavar="L.yaml", help="layout file to write")
    s.add_argument(
        "--twin-plates",
        type=int,
        default=0,
        metavar="M",
        help="of the --count plates, the last M chosen also for views that tell the arm from "
        "its kinematic twins (roll-pitch-roll flips: what a cold start from one view needs; "
        "default 0)",
    )
    s.add_argument(
        "--extend",
        metavar="L0.yaml",
        help="keep this layout's plates (ids, poses: already mounted) and add plates to it "
        "up to --count",
    )
    s.add_argument(
        "--floor-plates",
        type=int,
        default=0,
        metavar="F",
        help="also F plates on the floor around the base (link base: each camera's extrinsic "
        "at any arm pose, what a cold start needs; default 0)",
    )
    s.add_argument(
        "--floor-size",
        type=float,
        default=0.12,
        help="black-square side of each floor plate [m] (default 0.12: the floor has room)",
    )
    _view_args(s)
    s.add_argument(
        "--size",
        type=float,
        default=0.08,
        help="black-square side of each plate [m] (default 0.08)",
    )
    s.set_defaults(func=cmd_suggest)
    c = msub.add_parser(
        "check", help="predicted per-joint 1-sigma of a layout, weak joints, home views"
    )
    c.add_argument(
        "layout", help="layout file (markers: [...]) or a scenario whose markers to check"
    )
    c.add_argument("--scenario", help="scenario (cameras, reference, environment)")
    c.add_argument(
        "--png-dir",
        metavar="DIR",
        help="write each camera's view at home with the "
        "plates outlined "
        "(default: beside the layout)",
    )
    _view_args(c)
    c.set_defaults(func=cmd_check)
    p = msub.add_parser("print", help="a printable sheet of the plates at true scale (PDF)")
    p.add_argument("layout")
    p.add_argument("--out", required=True, metavar="plates.pdf")
    p.add_argument("--dictionary", default="DICT_4X4_50")
    p.set_defaults(func=cmd_print)


def _view_args(p) -> None:
    p.add_argument(
        "--cameras",
        choices=("scenario", "shell"),
        default=None,
        help="the scenario's cameras, or any camera on a shell around the cell "
        "(default: scenario when one is given, else shell)",
    )
    p.add_argument("--shell-count", type=int, default=24, help="cameras on the shell (default 24)")
    p.add_argument(
        "--shell-radius",
        type=float,
        nargs=2,
        default=(1.4, 2.5),
        metavar=("MIN", "MAX"),
        help="shell radii from the base [m] (default 1.4 2.5)",
    )
    p.add_argument(
        "--poses", type=int, default=16, help="poses sampled along the reference (default 16)"
    )
    p.add_argument(
        "--spread-deg",
        type=float,
        default=None,
        help="also sample poses within this many degrees of home (default: 20 without "
        "a "
        "scenario, else 0)",
    )
    p.add_argument("--seed", type=int, default=0)


def _scenario(a, robot: str | None):
    """The scenario of a markers verb; with ``robot`` (suggest) that robot and no markers yet."""
    from visarm_core.scenario import load_scenario, validate_scenario

    if a.scenario:
        return load_scenario(
            a.scenario, None if robot is None else {"markers": [], "robot": robot}
        )
    if robot is None:
        raise UsageError("--scenario is needed (the robot, cameras and reference come from it)")
    return validate_scenario(
        {"name": "markers", "robot": robot, "duration_s": 10.0, "markers": []}, base_dir=Path.cwd()
    )


def _views(a, s):
    """Cameras and poses of a markers verb."""
    from visarm_core import layout as L
    from visarm_core.model import RobotModel
    from visarm_core.robots import get_robot

    spec = get_robot(s.robot)
    model = RobotModel(spec)
    spread = a.spread_deg if a.spread_deg is not None else (0.0 if a.scenario else 20.0)
    poses = L.trajectory_poses(s, a.poses, model) if a.scenario else np.zeros((0, spec.n))
    if spread > 0 or not len(poses):
        extra = L.random_poses(spec, s.home_deg, max(a.poses, 2), spread, a.seed)
        poses = extra if not len(poses) else np.concatenate([poses, extra[1:]])
    mode = a.cameras or ("scenario" if a.scenario else "shell")
    if mode == "shell":
        cams = L.shell_cameras(
            model, poses[0], a.shell_count, a.seed, *a.shell_radius, poses=poses
        )
    else:
        cams = s.cameras
    return cams, poses, mode


def _kept_plates(a, spec) -> list:
    """The plates of ``--extend`` (none without it), checked against ``--count``."""
    from visarm_core.scenario import load_markers_file

    if not a.extend:
        return []
    path = Path(a.extend)
    if not path.is_file():
        raise UsageError(f"{path}: layout file not found (--extend)")
    kept = load_markers_file(path, spec.marker_links)
    if len(kept) > a.count:
        raise UsageError(f"--extend {path} has {len(kept)} plates, more than --count {a.count}")
    if a.twin_plates > a.count - len(kept):
        raise UsageError(
            f"--twin-plates {a.twin_plates}: only {a.count - len(kept)} plates are added"
        )
    return kept


def cmd_suggest(a) -> int:
    from visarm_core import layout as L
    from visarm_core.layout import format_sigma
    from visarm_core.robots import get_robot
    from visarm_core.scenario import as_dict, dictionary_size
    from visarm_core.sim_world import World

    if a.count < 1 or a.count > 250:
        raise UsageError(f"--count must be in 1..250, got {a.count}")
    if not 0.01 <= a.size <= 0.5:
        raise UsageError(f"--size must be in 0.01..0.5 m, got {a.size}")
    if not 0 <= a.twin_plates <= a.count:
        raise UsageError(f"--twin-plates must be in 0..--count ({a.count}), got {a.twin_plates}")
    if not 0 <= a.floor_plates <= 32 or not 0.01 <= a.floor_size <= 0.5:
        raise UsageError("--floor-plates must be in 0..32 and --floor-size in 0.01..0.5 m")
    s = _scenario(a, a.robot)
    spec = get_robot(s.robot)
    cams, poses, mode = _views(a, s)
    t0 = time.monotonic()
    world = World(s)
    try:
        kept = _kept_plates(a, spec)
        plates = L.layout_candidates(kept) + L.candidates(world, a.size, s.marker_dictionary)
        if not plates:
            raise UsageError(
                f"robot '{spec.name}': no link has collision geometry to put plates on"
            )
        print(
            f"visarm markers suggest: {len(plates)} candidate plates on "
            f"{len({p.link for p in plates})} links, "
            f"{len(cams)} camera(s) ({mode}), {len(poses)} poses",
            flush=True,
        )
        table = L.InfoTable(world, plates, cams, poses, dict_name=s.marker_dictionary)
        floor = L.floor_plates(world, a.floor_plates, a.floor_size, 0) if a.floor_plates else []
    finally:
        world.close()
    top = a.count + 2
    keep = list(range(len(kept)))
    steps = [keep[: k + 1] for k in keep] + L.greedy(
        table,
        plates,
        top,
        keep=keep,
        dict_name=s.marker_dictionary,
        decide_from=a.count - a.twin_plates if a.twin_plates else None,
        progress=lambda k, f, c: (
            print(f"  plate {k:3d}: {c.link}", flush=True) if k % 4 == 0 else None
        ),
    )
    if len(steps) < a.count:
        print(f"warning: only {len(steps)} plates fit without overlapping", file=sys.stderr)
    print(
        "predicted per-joint 1-sigma [deg] (worst camera, RMS over the poses; "
        f"{time.monotonic() - t0:.0f} s):"
    )
    print(
        "  plates  " + " ".join(f"{'q' + str(j + 1):>6}" for j in range(spec.n)) + "  cameras "
        "<= 1 deg  twins decided"
    )
    for k in range(max(1, a.count - 2), top + 1):
        if k > len(steps):
            break
        pr = table.predict(steps[k - 1])
        ok = float(np.mean(np.degrees(pr.sigma.max(1)) <= 1.0))
        mark = " <- written" if k == min(a.count, len(steps)) else ""
        print(
            f"  {k:6d}  {format_sigma(spec, pr.worst())}  {100 * ok:5.1f} %  "
            f"{100 * pr.decided_frac.mean():10.1f} %{mark}"
        )
    chosen = steps[min(a.count, len(steps)) - 1]
    pr = table.predict(chosen)
    first = max((m.id for m in kept), default=-1) + 1  # added plates: ids after the kept ones
    markers = kept + [plates[k].as_marker(first + j) for j, k in enumerate(chosen[len(kept) :])]
    nxt = max((m.id for m in markers), default=-1) + 1
    markers += [dataclasses.replace(m, id=nxt + k) for k, m in enumerate(floor)]
    cmd = " ".join(
        ["visarm markers suggest", a.robot]
        + (["--scenario", a.scenario] if a.scenario else [])
        + [
            "--count",
            str(a.count),
            "--out",
            a.out,
        ]
        + (["--twin-plates", str(a.twin_plates)] if a.twin_plates else [])
        + (["--extend", a.extend] if a.extend else [])
        + [
            "--cameras",
            mode,
            "--shell-count",
            str(a.shell_count),
            "--poses",
            str(a.poses),
        ]
        + (["--spread-deg", str(a.spread_deg)] if a.spread_deg is not None else [])
        + (
            ["--floor-plates", str(a.floor_plates), "--floor-size", str(a.floor_size)]
            if a.floor_plates
            else []
        )
        + ["--size", str(a.size), "--seed", str(a.seed)]
    )
    header = (
        f"# Marker layout for robot '{spec.name}' ({len(markers)} plates, {len(cams)} "
        f"{mode} camera(s), "
        f"{len(poses)} poses): `{cmd}`\n"
        "# Predicted per-joint 1-sigma [deg], worst camera: "
        f"{format_sigma(spec, pr.worst()).strip()}; views telling the arm from its kinematic "
        f"twins: {100 * pr.decided_frac.mean():.0f} %\n"
        "# Plates stand off the link's collision geometry; print them with `visarm markers "
        "print`.\n"
    )
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        header
        + yaml.safe_dump(
            {"markers": [as_dict(m) for m in markers]}, sort_keys=False, default_flow_style=None
        )
    )
    print(
        f"layout: {out} ({len(markers)} plates{f', {len(floor)} on the floor' if floor else ''})"
    )
    size = dictionary_size(s.marker_dictionary)
    if max(m.id for m in markers) >= size:
        print(
            f"note: ids up to {max(m.id for m in markers)} need a dictionary of more than {size} "
            "markers: give the scenario marker_dictionary: DICT_4X4_100",
            file=sys.stderr,
        )
    return 0


def cmd_check(a) -> int:
    from visarm_core import layout as L
    from visarm_core.layout import format_sigma
    from visarm_core.robots import get_robot
    from visarm_core.scenario import load_markers_file

    lp = Path(a.layout)
    if not lp.is_file():
        raise UsageError(f"{lp}: layout file not found")
    doc = yaml.safe_load(lp.read_text()) or {}
    is_scenario = isinstance(doc, dict) and "robot" in doc
    if is_scenario and not a.scenario:
        a.scenario = str(lp)
    s = _scenario(a, None)  # the scenario as it is: its robot, cameras, reference
    spec = get_robot(s.robot)
    markers = s.markers if is_scenario else load_markers_file(lp, spec.marker_links)
    s = s.replace(markers=markers)
    cams, poses, mode = _views(a, s)
    pred, table = L.predict_layout(s, markers, cams, poses)
    print(
        f"visarm markers check: {len(markers)} plates, {len(cams)} camera(s) ({mode}), "
        f"{len(poses)} poses"
    )
    print(
        "  camera   home plates  frames >= 2 plates  twins decided  "
        + " ".join(f"{'q' + str(j + 1):>6}" for j in range(spec.n))
    )
    for c, name in enumerate(pred.cameras):
        print(
            f"  {name:<8} {pred.home_visible[c]:11d}  {100 * pred.visible_frac[c]:17.0f} %  "
            f"{100 * pred.decided_frac[c]:12.0f} %  {format_sigma(spec, pred.sigma[c])}"
        )
    print(f"  worst                                   {format_sigma(spec, pred.worst())}")
    problems = L.view_problems(s, pred, a.scenario)
    for p in problems:
        print(f"warning: {p}")
    if not problems:
        print("  every camera calibrates and every joint is observed (predicted 1-sigma <= 2 deg)")
    if mode == "scenario":
        png_dir = Path(a.png_dir) if a.png_dir else lp.parent
        for p in home_views_png(s, markers, table, png_dir, lp.stem):
            print(f"  view: {p}")
    return 0


def home_views_png(s, markers: list, table, folder: Path, stem: str) -> list[Path]:
    """Each scenario camera's render at home with every plate outlined (green: predicted seen)."""
    import cv2

    from visarm_core import markers as mk
    from visarm_core.camera import PinholeCamera
    from visarm_core.sim_world import World

    world = World(s.replace(markers=markers), markers=True, renderer="auto")
    out = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for c, cam_cfg in enumerate(s.cameras):
            cam = PinholeCamera.from_scenario(cam_cfg)
            img = cv2.cvtColor(world.render(cam), cv2.COLOR_RGB2BGR)
            for k, m in enumerate(markers):
                T = world.marker_pose(m.id)
                h = m.size_m * mk.plate_scale(s.marker_dictionary) / 2
                pts = np.array(
                    [
                        T[:3, 3] + u * T[:3, 0] + v * T[:3, 1]
                        for u, v in ((-h, h), (h, h), (h, -h), (-h, -h))
                    ]
                )
                uv = cam.project(pts)
                pc = (np.linalg.inv(cam.T_world_cam) @ np.c_[pts, np.ones(4)].T)[2]
                if np.any(pc <= 0):
                    continue
                seen = bool(table.seen[c, 0, k])
                col = (0, 200, 0) if seen else (0, 0, 230)
                cv2.polylines(img, [np.round(uv).astype(np.int32)], True, col, 1, cv2.LINE_AA)
                cv2.putText(
                    img,
                    str(m.id),
                    tuple(np.round(uv.mean(0)).astype(int)),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.35,
                    col,
                    1,
                    cv2.LINE_AA,
                )
            cv2.putText(
                img,
                f"{cam_cfg.name}: {int(table.seen[c, 0].sum())} plates seen at home (green)",
                (8, 18),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                (20, 20, 20),
                1,
                cv2.LINE_AA,
            )
            p = folder / f"{stem}_{cam_cfg.name}_home.png"
            cv2.imwrite(str(p), img)
            out.append(p)
    finally:
        world.close()
    return out


def cmd_print(a) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    from visarm_core import markers as mk

    lp = Path(a.layout)
    if not lp.is_file():
        raise UsageError(f"{lp}: layout file not found")
    doc = yaml.safe_load(lp.read_text()) or {}
    markers = doc.get("markers") if isinstance(doc, dict) else None
    if not isinstance(markers, list) or not markers:
        raise UsageError(f"{lp}: expected 'markers:' with a list of plates")
    if a.dictionary not in mk._CELLS:
        raise UsageError(f"--dictionary: unknown '{a.dictionary}' (known: {', '.join(mk._CELLS)})")
    page_w, page_h, margin = 0.210, 0.297, 0.012  # A4 [m]
    scale = mk.plate_scale(a.dictionary)
    pages, cur, x, y, row_h = [], [], margin, margin + 0.03, 0.0
    for m in markers:
        side = float(m["size_m"]) * scale
        if side > page_w - 2 * margin:
            raise UsageError(f"plate {m['id']}: {side:.3f} m does not fit on an A4 page")
        if x + side > page_w - margin:
            x, y, row_h = margin, y + row_h + 0.012, 0.0
        if y + side + 0.012 > page_h - margin:
            pages.append(cur)
            cur, x, y, row_h = [], margin, margin + 0.03, 0.0
        cur.append((m, x, y, side))
        x += side + 0.008
        row_h = max(row_h, side)
    pages.append(cur)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    inch = 0.0254
    with PdfPages(out) as pdf:
        for pi, page in enumerate(pages):
            fig = plt.figure(figsize=(page_w / inch, page_h / inch))
            ax = fig.add_axes([0, 0, 1, 1])
            ax.set_xlim(0, page_w)
            ax.set_ylim(page_h, 0)
            ax.axis("off")
            ax.plot([margin, margin + 0.1], [margin + 0.01] * 2, "k-", lw=2)
            ax.text(
                margin,
                margin + 0.02,
                f"10 cm scale bar - print at 100 % - {lp.name} page {pi + 1}/{len(pages)}",
                fontsize=7,
                va="top",
            )
            for m, x0, y0, side in page:
                img = mk.marker_texture(a.dictionary, int(m["id"]), px_per_cell=40)
                ax.imshow(img, extent=(x0, x0 + side, y0 + side, y0), interpolation="nearest")
                ax.add_patch(plt.Rectangle((x0, y0), side, side, fill=False, lw=0.3, ec="0.6"))
                ax.text(
                    x0,
                    y0 + side + 0.002,
                    f"id {m['id']}  {m['link']}  {1000 * float(m['size_m']):.0f} mm",
                    fontsize=5,
                    va="top",
                )
            pdf.savefig(fig)
            plt.close(fig)
    print(
        f"visarm markers print: {len(markers)} plates on {len(pages)} A4 page(s) at true "
        f"scale: {out}"
    )
    return 0
