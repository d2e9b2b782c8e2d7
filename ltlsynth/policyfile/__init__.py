"""The policy file: save, load, validate (above :mod:`ltlsynth.spec` and :mod:`ltlsynth.synth`).

:mod:`~ltlsynth.policyfile.files` writes and reads policy and checkpoint files;
:mod:`~ltlsynth.policyfile.integrity` seals them with a content digest and checks every
field, including that the embedded spec translates to the stored automaton (which is why
this package sits above the spec and the learner).
"""

from __future__ import annotations

from ltlsynth.policyfile.files import load_policy as load_policy
from ltlsynth.policyfile.files import read_torch_dict as read_torch_dict
from ltlsynth.policyfile.files import save_policy as save_policy
from ltlsynth.policyfile.files import write_torch_atomic as write_torch_atomic
from ltlsynth.policyfile.integrity import validate_checkpoint as validate_checkpoint
from ltlsynth.policyfile.integrity import validate_policy as validate_policy
