"""Cross-check LTL translators against each other and against ltlsynth's LTL semantics.

The checks follow LBTT (Tauriainen, Heljanko: *Testing LTL formula translation into Büchi
automata*, STTT 4(1), 2002) and Spot's ltlcross, which clones it.  For a formula φ every tool
``i`` translates φ into ``P_i`` and ¬φ into ``N_i``; then

1. **intersection**: ``P_i ⊗ N_j`` is empty for all ``i, j`` (else the shortest lasso word we
   find is accepted by both, so one of them is wrong);
2. **semantics** (ltlsynth's addition): on ``K`` random lasso words ``u·v^ω`` each ``P_i``
   accepts exactly the words where φ holds (:func:`ltlsynth.ltl.semantics.holds`) and each
   ``N_i`` exactly the others;
3. **cross-comparison**: on a random labelled state space ``S`` without deadlocks, the set of
   states of ``S`` from which ``P_i ⊗ S`` has an accepting run is the same for every ``i``
   (likewise for the ``N_i``);
4. **consistency**: for every ``i`` those two sets cover all of ``S``: each infinite path of
   ``S`` satisfies φ or ¬φ, so ``P_i`` or ``N_i`` must accept it.

Every failure carries a lasso word; because we have a semantic oracle, the message also says
whether φ holds on it, which tells which automaton is wrong.  Tools are shell commands with
ltlcross's ``%`` sequences (see :func:`expand_command`) or in-process callables; a tool that
times out, crashes or prints something unreadable is a per-tool failure, never an exception.

The package holds one job per module: :mod:`~ltlsynth.crosscheck.tools` (tools and running
them), :mod:`~ltlsynth.crosscheck.words` (lasso words), :mod:`~ltlsynth.crosscheck.spot` (Spot as
a reference), :mod:`~ltlsynth.crosscheck.statespace` (random state spaces),
:mod:`~ltlsynth.crosscheck.checks` (the four checks and the driver),
:mod:`~ltlsynth.crosscheck.grind` (shrinking) and :mod:`~ltlsynth.crosscheck.output`.
"""

from __future__ import annotations

from ltlsynth.crosscheck.checks import CrosscheckResult as CrosscheckResult
from ltlsynth.crosscheck.checks import Failure as Failure
from ltlsynth.crosscheck.checks import Row as Row
from ltlsynth.crosscheck.checks import check_formula as check_formula
from ltlsynth.crosscheck.checks import crosscheck as crosscheck
from ltlsynth.crosscheck.grind import grind as grind
from ltlsynth.crosscheck.grind import mutations as mutations
from ltlsynth.crosscheck.output import summary_table as summary_table
from ltlsynth.crosscheck.output import write_csv as write_csv
from ltlsynth.crosscheck.output import write_json as write_json
from ltlsynth.crosscheck.spot import SpotComparison as SpotComparison
from ltlsynth.crosscheck.spot import compare_with_spot as compare_with_spot
from ltlsynth.crosscheck.spot import spot_difference as spot_difference
from ltlsynth.crosscheck.statespace import StateSpace as StateSpace
from ltlsynth.crosscheck.statespace import accepting_states as accepting_states
from ltlsynth.crosscheck.statespace import random_state_space as random_state_space
from ltlsynth.crosscheck.tools import SPOT_KINDS as SPOT_KINDS
from ltlsynth.crosscheck.tools import Tool as Tool
from ltlsynth.crosscheck.tools import ToolRun as ToolRun
from ltlsynth.crosscheck.tools import expand_command as expand_command
from ltlsynth.crosscheck.tools import read_automaton as read_automaton
from ltlsynth.crosscheck.tools import remove_operators as remove_operators
from ltlsynth.crosscheck.tools import run_tool as run_tool
from ltlsynth.crosscheck.tools import spot_translate as spot_translate
from ltlsynth.crosscheck.words import Lasso as Lasso
from ltlsynth.crosscheck.words import canonical_lasso as canonical_lasso
from ltlsynth.crosscheck.words import format_word as format_word
from ltlsynth.crosscheck.words import shortest_accepting_lasso as shortest_accepting_lasso
from ltlsynth.crosscheck.words import witness_lassos as witness_lassos
