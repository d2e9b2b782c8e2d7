"""ltlsynth.synth: LCNFQ policy synthesis (Hasanbeig, Abate, Kroening, arXiv 1809.07823).

Importing this package imports torch; ``import ltlsynth`` alone does not.
"""

from ltlsynth.synth.experience import ExperienceSet as ExperienceSet
from ltlsynth.synth.experience import collect_episodes as collect_episodes
from ltlsynth.synth.lcnfq import CycleRecord as CycleRecord
from ltlsynth.synth.lcnfq import LcnfqConfig as LcnfqConfig
from ltlsynth.synth.lcnfq import LcnfqResult as LcnfqResult
from ltlsynth.synth.lcnfq import Trainer as Trainer
from ltlsynth.synth.lcnfq import rollout as rollout
from ltlsynth.synth.lcnfq import train as train
from ltlsynth.synth.policy import Policy as Policy
from ltlsynth.synth.qnets import QNets as QNets
