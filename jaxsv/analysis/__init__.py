"""Analysis of any :class:`jaxsv.system.System`: operating points, linearisation, frequency
responses and servovalve metrics, linear fault models, nonlinear (bench-like) frequency
responses, static characteristics, envelopes over operating grids, and sensitivities."""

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
