"""Analysis of any :class:`jaxsv.system.System`: operating points, linearisation, frequency
responses and servovalve metrics, linear fault models, nonlinear (bench-like) frequency
responses, static characteristics, envelopes over operating grids, and sensitivities."""

from .datasheet import datasheet as datasheet
from .envelope import Envelope as Envelope
from .envelope import frequency_envelope as frequency_envelope
from .envelope import grid_params as grid_params
from .fault_models import LinearFaultModel as LinearFaultModel
from .fault_models import linear_fault_model as linear_fault_model
from .fault_models import simulate_linear as simulate_linear
from .frequency import Bode as Bode
from .frequency import ServoMetrics as ServoMetrics
from .frequency import bode as bode
from .frequency import default_frequencies as default_frequencies
from .frequency import frequency_response as frequency_response
from .frequency import servo_metrics as servo_metrics
from .linear import StateSpace as StateSpace
from .linear import TransferFunction as TransferFunction
from .linear import linearize as linearize
from .linear import transfer_function as transfer_function
from .operating_point import OperatingPoint as OperatingPoint
from .operating_point import OperatingPointError as OperatingPointError
from .operating_point import operating_point as operating_point
from .sensitivity import Sensitivity as Sensitivity
from .sensitivity import bode_family as bode_family
from .sensitivity import normalized_sensitivities as normalized_sensitivities
from .sensitivity import valve_figures as valve_figures
from .static import StaticCharacteristics as StaticCharacteristics
from .static import flow_curve as flow_curve
from .static import flow_pressure_family as flow_pressure_family
from .static import leakage_curve as leakage_curve
from .static import pressure_curve as pressure_curve
from .static import quasi_static_sweep as quasi_static_sweep
from .static import static_characteristics as static_characteristics
from .swept_sine import SineResponse as SineResponse
from .swept_sine import stepped_sine as stepped_sine
