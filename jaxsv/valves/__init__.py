"""Valve families: each module defines a parameter set, the valve as a system part, and
registers its faults. Now: the two-stage flapper-nozzle valve (seeds 000, 001)."""

from . import two_stage_faults as _two_stage_faults  # noqa: F401  (registers the faults)
from .two_stage import TwoStageParams as TwoStageParams
from .two_stage import TwoStageValve as TwoStageValve
