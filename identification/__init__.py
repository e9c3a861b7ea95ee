"""Identification: fitting physical parameters and fault magnitudes to bench data.

Built on :mod:`jaxsv` (which never imports this package). The fitting machinery, bench-data
readers and fault diagnosis arrive with their own issues; for now this package holds the
residual that every time-domain fit is built on.
"""

from .residuals import time_residuals as time_residuals
