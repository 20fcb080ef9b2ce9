"""`python -m slflc` runs the command line."""

from slflc.cli import main

main()
