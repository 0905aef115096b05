"""``visarm bag recover IN.mcap OUT.mcap``: give a damaged bag (a recorder killed, a full disk,
a power cut) back to the standard readers."""

from __future__ import annotations

from pathlib import Path

from ..errors import UsageError


def add_parser(sub) -> None:
    """The ``visarm bag`` subcommand's arguments."""
    p = sub.add_parser("bag", help="bag tools: recover a damaged recording")
    bsub = p.add_subparsers(dest="bag_cmd", required=True)
    r = bsub.add_parser(
        "recover", help="rewrite a damaged bag with its summary (at most the last chunk lost)"
    )
    r.add_argument("input", metavar="IN.mcap")
    r.add_argument("output", metavar="OUT.mcap")
    r.set_defaults(func=main)


def main(a) -> int:
    """Recover ``a.input`` into ``a.output``; exit 0 (1 when nothing could be read)."""
    from visarm_core.bag import BagError, recover

    if Path(a.output).resolve() == Path(a.input).resolve():
        raise UsageError("OUT must be a new file (the damaged bag is kept as it is)")
    try:
        r = recover(a.input, a.output)
    except BagError as e:
        raise UsageError(str(e)) from None
    state = f"damaged ({r.reason}); everything before the damage" if r.damaged else "intact"
    print(
        f"visarm bag recover: {a.input} {state}: {r.messages} messages and {r.attachments} "
        f"attachment(s) written to {a.output}"
    )
    return 0 if r.messages or not r.damaged else 1
