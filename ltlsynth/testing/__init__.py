"""Testing helpers for users: hypothesis strategies for formulas, words and automata."""
