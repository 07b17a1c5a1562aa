"""``python -m jaxnav.eval``: see :mod:`jaxnav.eval.cli`."""

from jaxnav.cli import run_main
from jaxnav.eval.cli import main

run_main(main)
