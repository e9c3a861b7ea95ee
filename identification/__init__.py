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

from .experiments import FrequencyDomain as FrequencyDomain
from .experiments import StaticCurveExperiment as StaticCurveExperiment
from .experiments import TimeDomain as TimeDomain
from .experiments import fit_settings as fit_settings
from .fit import FitError as FitError
from .fit import FitResult as FitResult
from .fit import fit as fit
from .free import FreeParameters as FreeParameters
from .free import free_parameters as free_parameters
from .rational import RationalFit as RationalFit
from .rational import levy_fit as levy_fit
from .rational import physical_initialisation as physical_initialisation
from .rational import sanathanan_koerner as sanathanan_koerner
from .residuals import time_residuals as time_residuals
