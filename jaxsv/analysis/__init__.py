"""Analysis of any :class:`jaxsv.system.System`: operating points, linearisation, frequency
responses and servovalve metrics, linear fault models, nonlinear (bench-like) frequency
responses, static characteristics, envelopes over operating grids, and sensitivities."""

from ..lazy import lazy_package

_NAMES = {  # submodule -> the names it gives the package
    "datasheet": ("datasheet",),
    "envelope": ("Envelope", "frequency_envelope", "grid_params"),
    "fault_models": ("LinearFaultModel", "linear_fault_model", "simulate_linear"),
    "frequency": ("Bode", "ServoMetrics", "bode", "default_frequencies", "frequency_response", "servo_metrics"),
    "linear": ("StateSpace", "TransferFunction", "linearize", "transfer_function"),
    "operating_point": ("OperatingPoint", "OperatingPointError", "operating_point"),
    "sensitivity": ("Sensitivity", "bode_family", "normalized_sensitivities", "valve_figures"),
    "static": ("StaticCharacteristics", "flow_curve", "flow_pressure_family", "leakage_curve", "pressure_curve",
               "quasi_static_sweep", "static_characteristics"),
    "swept_sine": ("SineResponse", "stepped_sine"),
}

# names load on first use: a command that needs one of them (the command line's error types
# need OperatingPointError) imports its module alone, not every analysis (1 s of imports)
lazy_package(__name__, {name: (module, name) for module, names in _NAMES.items() for name in names}, submodules=(
    "datasheet", "envelope", "fault_models", "frequency", "linear", "operating_point",
    "quasi_static", "sensitivity", "static", "static_curves", "static_figures", "swept_sine",
))

__all__ = [name for names in _NAMES.values() for name in names]
