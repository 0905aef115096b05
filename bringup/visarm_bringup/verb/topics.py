"""``visarm topics``: print the topic table."""

from __future__ import annotations


def add_parser(sub) -> None:
    """The ``visarm topics`` subcommand's arguments."""
    p = sub.add_parser("topics", help="print the topic table")
    p.set_defaults(func=main)


def main(a) -> int:
    from visarm_ros.topics import markdown_table

    print(markdown_table())
    return 0
