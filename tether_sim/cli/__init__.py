"""Subcommands of ``tether-sim``: plain modules, each with ``NAME``, ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``, listed in :data:`tether_sim.cli.main.COMMANDS`.  Shared option helpers live in
:mod:`tether_sim.cli.options`.  Nothing registers itself on import, and no module here imports
:mod:`tether_sim.cli.main`.
"""
