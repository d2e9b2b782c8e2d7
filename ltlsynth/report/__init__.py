"""ltlsynth.report."""
