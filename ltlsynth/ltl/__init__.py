"""The LTL front end: formulas, parser, printers, rewriting, and lasso semantics."""

from ltlsynth.ltl import printer as _printer  # noqa: F401  (installs str(f): Spot syntax)
