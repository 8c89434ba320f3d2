"""Parameter identification: plant parameters estimated from logged rig data, written as a config.

An output-error fit through the plant itself (:mod:`.segments` replays short segments of the log
through :class:`~hydromj.physics.plant.Plant`; :mod:`.fit` runs ``scipy.optimize.least_squares``),
with confidence intervals, correlations and a held-out validation (:mod:`.validation`). The data
comes from CSV, Parquet or a run folder (:mod:`.data`); the unknowns are config keys
(:mod:`.parameters`); the result is a TOML config (:mod:`.config_file`). docs/identification.md
describes the method.

>>> from hydromj.analysis.identify import load_data, identify   # doctest: +SKIP
>>> result = identify(load_data("run_folder"), "hydraulics.bulk_modulus,friction.coulomb")  # doctest: +SKIP
"""

from .config_file import IDENTIFY_MARKER, write_config
from .data import DataError, IdentificationData, from_run, load_data, with_sensors
from .fit import IdentificationResult, cut_segments, identify
from .parameters import IDENTIFIABLE, ParameterSet, parse_parameters
from .segments import FitOptions
from .validation import Validation, nrmse_fit, plot_validation

__all__ = ["identify", "IdentificationResult", "FitOptions", "load_data", "from_run", "with_sensors",
           "IdentificationData", "DataError", "parse_parameters", "ParameterSet", "IDENTIFIABLE",
           "write_config", "IDENTIFY_MARKER", "Validation", "nrmse_fit", "plot_validation", "cut_segments"]
