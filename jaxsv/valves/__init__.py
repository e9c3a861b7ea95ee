"""Valve families: each registers a :class:`jaxsv.family.Family` record (parameter set, valve
part per drive, faults, bench adapter). Now: the two-stage flapper-nozzle valve (seeds 000, 001), the double-redundancy valve
(seed 002) and the direct-drive valve (seed 003)."""

from . import ddv_family as _ddv_family  # noqa: F401  (registers the family)
from . import drehsv_family as _drehsv_family  # noqa: F401  (registers the family)
from . import two_stage_family as _two_stage_family  # noqa: F401  (registers the family)
from .two_stage import TwoStageParams as TwoStageParams
from .two_stage import TwoStageValve as TwoStageValve
