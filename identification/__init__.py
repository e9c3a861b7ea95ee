"""Identification: fitting physical parameters and fault magnitudes to bench data.

Built on :mod:`jaxsv` (which never imports this package):

* :mod:`~identification.readers`: bench exports (time histories, frequency responses, static
  curves) read into SI, with errors that name file, row and column;
* :mod:`~identification.experiments`: what is compared with the model (time domain, frequency
  domain, static curves), as noise-scaled residuals;
* :mod:`~identification.free`: the free parameters and their bounded transforms;
* :mod:`~identification.fit`: Levenberg-Marquardt / Gauss-Newton / optax fits with multi-start,
  robust losses, covariance, identifiability, save and reload;
* :mod:`~identification.rational`: the linear route of seed 001: Levy and Sanathanan-Koerner
  rational fits to frequency responses, mapped back to physical parameters;
* :mod:`~identification.residuals`: the plain time-domain residual.
"""

from jaxsv.lazy import lazy_package

# names load on first use (``jaxsv inspect`` imports no JAX)
lazy_package(__name__, {
    "FrequencyDomain": ("experiments", "FrequencyDomain"),
    "StaticCurveExperiment": ("experiments", "StaticCurveExperiment"),
    "TimeDomain": ("experiments", "TimeDomain"),
    "fit_settings": ("experiments", "fit_settings"),
    "FitError": ("fit", "FitError"),
    "FitResult": ("fit", "FitResult"),
    "fit": ("fit", "fit"),
    "FreeParameters": ("free", "FreeParameters"),
    "free_parameters": ("free", "free_parameters"),
    "RationalFit": ("rational", "RationalFit"),
    "levy_fit": ("rational", "levy_fit"),
    "physical_initialisation": ("rational", "physical_initialisation"),
    "sanathanan_koerner": ("rational", "sanathanan_koerner"),
    "time_residuals": ("residuals", "time_residuals"),
})
