"""The command line, ``slflc``: one module per group of commands (paper, simulation, vehicle,
experiments, bench), the options they share (options) and how they end (errors)."""

from slflc.cli.group import main

__all__ = ["main"]
