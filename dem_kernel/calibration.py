"""Calibration of the contact thermal resistance eta against a target conductivity."""
from __future__ import annotations

import math

import numpy as np

from .batch3d import make_batch
from .packing import Packing
from .params import DEMParams


def calibrate_eta(packing: Packing, target_conductivity: float,
                  params: DEMParams | None = None) -> float:
    """Thermal resistance eta (K/(W m)) giving a mean bulk conductivity
    ``tr k / d = target_conductivity`` (W/(m K)) for this packing (d = 2 or 3).

    k is proportional to 1/eta (Eq. 13 rebuilt), so one evaluation suffices:
    ``eta = eta_0 * k(eta_0) / target``.
    """
    if not (target_conductivity > 0 and math.isfinite(target_conductivity)):
        raise ValueError("target_conductivity must be positive")
    params = DEMParams() if params is None else params
    b = make_batch(packing, 1, params)
    k = b.committed_response().conductivity[0]
    kmean = np.trace(k) / packing.dim
    if kmean <= 0:
        raise ValueError("packing has no contacts: conductivity is zero")
    return float(params.eta * kmean / target_conductivity)
