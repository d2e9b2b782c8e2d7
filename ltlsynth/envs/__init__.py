"""Labelled continuous-state environments: the protocol, regions, TOML maps, the Mars tasks."""
