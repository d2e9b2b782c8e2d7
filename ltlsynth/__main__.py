"""Run the command line: ``python -m ltlsynth``."""

from ltlsynth.cli import main

main()
