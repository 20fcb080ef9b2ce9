"""The command line, ``slflc``: its commands and the benchmarks ``slflc bench`` runs."""

from slflc.cli.commands import main

__all__ = ["main"]
