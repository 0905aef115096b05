"""The ``visarm`` subcommands, one module each (as ros2bag's ``verb/*.py``): every module has
``add_parser(subparsers)`` (its arguments, ``func`` set to its ``main(args) -> int``)."""

from . import bag, bench, check, contact, markers, play, replay, run, topics, up

#: in the order ``visarm --help`` lists them
VERBS = (run, up, check, replay, play, bag, bench, topics, markers, contact)
