"""ltlsynth.synth."""
