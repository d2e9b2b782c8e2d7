"""ltlsynth: LTL-constrained policy synthesis (LCNFQ) and certification.

The public API is re-exported here explicitly.  Importing ``ltlsynth`` never imports torch.
"""

from ltlsynth.errors import LtlsynthError as LtlsynthError
from ltlsynth.errors import ParseError as ParseError
from ltlsynth.ltl.formula import Formula as Formula
from ltlsynth.ltl.parser import parse as parse
from ltlsynth.ltl.rewrite import classify as classify
from ltlsynth.ltl.rewrite import nnf as nnf
from ltlsynth.ltl.rewrite import simplify as simplify
from ltlsynth.ltl.semantics import holds as holds

__version__ = "0.1.0"
