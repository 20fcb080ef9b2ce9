"""`python -m slflc.cli` runs the command line (as `python -m slflc` does)."""

from slflc.cli.group import main

main()
