"""The LTL front end: formulas, parser, printers, rewriting, and lasso semantics."""
