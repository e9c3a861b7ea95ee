"""Static characteristics of a servovalve (SAE ARP 490; seed 002 sec. 4.1): one import for the
three modules that do the work.

* :mod:`jaxsv.analysis.static_curves`: steady states along a continuation path and the bench
  curves read from them (:func:`steady_states`, :func:`flow_curve`, :func:`pressure_curve`,
  :func:`leakage_curve`, :func:`flow_pressure_family`, :class:`StaticCurve`), the bench
  set-ups (:func:`bench_systems`), the drive channel and the rated current;
* :mod:`jaxsv.analysis.quasi_static`: simulated slow current cycles (:func:`quasi_static_sweep`,
  :class:`QuasiStaticSweep`) and the figures that need them (:func:`hysteresis`,
  :func:`threshold`);
* :mod:`jaxsv.analysis.static_figures`: the figures read from the curves (:func:`flow_figures`,
  :func:`null_bias`, :func:`pressure_gain`, :func:`leakage`, :class:`StaticFigures`) and all of
  them for one valve (:func:`static_characteristics`).
"""

from . import quasi_static, static_curves, static_figures
from .quasi_static import QuasiStaticSweep as QuasiStaticSweep
from .quasi_static import Threshold as Threshold
from .quasi_static import hysteresis as hysteresis
from .quasi_static import quasi_static_sweep as quasi_static_sweep
from .quasi_static import threshold as threshold
from .static_curves import BENCH_UNITS as BENCH_UNITS
from .static_curves import FlowPressureFamily as FlowPressureFamily
from .static_curves import StaticCurve as StaticCurve
from .static_curves import bench_display as bench_display
from .static_curves import bench_systems as bench_systems
from .static_curves import drive_channel as drive_channel
from .static_curves import flow_curve as flow_curve
from .static_curves import flow_pressure_family as flow_pressure_family
from .static_curves import leakage_curve as leakage_curve
from .static_curves import linear_model as linear_model
from .static_curves import physical_pressures as physical_pressures
from .static_curves import pressure_curve as pressure_curve
from .static_curves import rated_current as rated_current
from .static_curves import steady_states as steady_states
from .static_figures import FlowFigures as FlowFigures
from .static_figures import Leakage as Leakage
from .static_figures import PressureGain as PressureGain
from .static_figures import StaticCharacteristics as StaticCharacteristics
from .static_figures import StaticFigures as StaticFigures
from .static_figures import flow_figures as flow_figures
from .static_figures import leakage as leakage
from .static_figures import null_bias as null_bias
from .static_figures import pressure_gain as pressure_gain
from .static_figures import static_characteristics as static_characteristics

__all__ = [*static_curves.__all__, *quasi_static.__all__, *static_figures.__all__]
