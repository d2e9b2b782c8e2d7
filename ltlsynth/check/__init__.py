"""ltlsynth.check."""
