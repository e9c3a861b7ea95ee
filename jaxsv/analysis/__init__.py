"""Analysis of any :class:`jaxsv.system.System`: operating points, linearisation, frequency
responses and servovalve metrics, linear fault models, nonlinear (bench-like) frequency
responses, static characteristics, envelopes over operating grids, and sensitivities."""

from ..lazy import lazy_package

# names load on first use: a command that needs one of them (the command line's error types
# need OperatingPointError) imports its module alone, not every analysis (1 s of imports)
lazy_package(__name__, {
    "datasheet": ("datasheet", "datasheet"),
    "Envelope": ("envelope", "Envelope"),
    "frequency_envelope": ("envelope", "frequency_envelope"),
    "grid_params": ("envelope", "grid_params"),
    "LinearFaultModel": ("fault_models", "LinearFaultModel"),
    "linear_fault_model": ("fault_models", "linear_fault_model"),
    "simulate_linear": ("fault_models", "simulate_linear"),
    "Bode": ("frequency", "Bode"),
    "ServoMetrics": ("frequency", "ServoMetrics"),
    "bode": ("frequency", "bode"),
    "default_frequencies": ("frequency", "default_frequencies"),
    "frequency_response": ("frequency", "frequency_response"),
    "servo_metrics": ("frequency", "servo_metrics"),
    "StateSpace": ("linear", "StateSpace"),
    "TransferFunction": ("linear", "TransferFunction"),
    "linearize": ("linear", "linearize"),
    "transfer_function": ("linear", "transfer_function"),
    "OperatingPoint": ("operating_point", "OperatingPoint"),
    "OperatingPointError": ("operating_point", "OperatingPointError"),
    "operating_point": ("operating_point", "operating_point"),
    "Sensitivity": ("sensitivity", "Sensitivity"),
    "bode_family": ("sensitivity", "bode_family"),
    "normalized_sensitivities": ("sensitivity", "normalized_sensitivities"),
    "valve_figures": ("sensitivity", "valve_figures"),
    "StaticCharacteristics": ("static", "StaticCharacteristics"),
    "flow_curve": ("static", "flow_curve"),
    "flow_pressure_family": ("static", "flow_pressure_family"),
    "leakage_curve": ("static", "leakage_curve"),
    "pressure_curve": ("static", "pressure_curve"),
    "quasi_static_sweep": ("static", "quasi_static_sweep"),
    "static_characteristics": ("static", "static_characteristics"),
    "SineResponse": ("swept_sine", "SineResponse"),
    "stepped_sine": ("swept_sine", "stepped_sine"),
}, submodules=(
    "datasheet", "envelope", "fault_models", "frequency", "linear", "operating_point",
    "quasi_static", "sensitivity", "static", "static_curves", "static_figures", "swept_sine",
))

__all__ = [
    "datasheet", "Envelope", "frequency_envelope", "grid_params", "LinearFaultModel",
    "linear_fault_model", "simulate_linear", "Bode", "ServoMetrics", "bode", "default_frequencies",
    "frequency_response", "servo_metrics", "StateSpace", "TransferFunction", "linearize",
    "transfer_function", "OperatingPoint", "OperatingPointError", "operating_point", "Sensitivity",
    "bode_family", "normalized_sensitivities", "valve_figures", "StaticCharacteristics",
    "flow_curve", "flow_pressure_family", "leakage_curve", "pressure_curve", "quasi_static_sweep",
    "static_characteristics", "SineResponse", "stepped_sine",
]
