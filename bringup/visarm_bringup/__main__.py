"""`python -m visarm_bringup`: the visarm command line."""

from .cli import run

run()
