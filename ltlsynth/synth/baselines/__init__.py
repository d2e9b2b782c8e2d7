"""ltlsynth.synth.baselines."""
