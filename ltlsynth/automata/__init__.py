"""Automata: the automaton type, LTL translation, LDBAs, minimisation, language checks, I/O.

Nothing under this package imports torch, gymnasium or the environments.
"""
