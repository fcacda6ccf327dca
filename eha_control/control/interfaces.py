# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The parts a controller is assembled from, as ``typing.Protocol`` (mypy checks them).

``BacksteppingController`` = an ``Estimator`` + a ``TimeTransformation`` + the law.
The estimators (``observer.FtdoEstimator``, ``baselines.LevantEstimator``,
``baselines.EsoEstimator``) turn measurements into the velocity estimates and
Delta_hat; the FTDO reads its channels through a ``FrontEnd`` (the full state,
or filtered outputs).  A class fits a protocol by its methods alone, no base
class: test/package/test_mypy.py checks every place one is plugged in.
"""

from typing import Protocol, Tuple

from eha_control.control.jets import Jet
from eha_control.control.signals import Measurement

Disturbances = Tuple[float, float, float]   # Delta_hat_2, Delta_hat_3, Delta_hat_5
Estimate = Tuple[float, float, Disturbances]    # x2_hat, x5_hat, Delta_hat
Channel = Tuple[float, float, float]        # (chi_i, chi_i', phi_i) of one FTDO channel


class Estimator(Protocol):
    """What the backstepping chain needs from an observer."""

    def prepare(self, dt: float) -> None:
        """Precompute for the nominal period dt (before the loop is timed)."""

    def reset(self, meas: Measurement, u: float) -> None:
        """Start from the current measurements, the valve holding u."""

    def update(self, meas: Measurement, u_prev: float, dt: float) -> Estimate:
        """Advance by dt with u_prev held over it; return (x2_hat, x5_hat, Delta_hat)."""

    def hold(self, u: float, t: float) -> None:
        """Hear that the valve holds u from time t on (a fault's safe value) until update."""


class FrontEnd(Protocol):
    """The FTDO's channel signals (chi_i, chi_i', phi_i), i = 2, 3, 5."""

    def prepare(self, dt: float) -> None:
        """Precompute for the nominal period dt."""

    def reset(self, meas: Measurement, u: float) -> None:
        """Start from the current measurements, the valve holding u."""

    def update(self, meas: Measurement, u_prev: float,
               dt: float) -> Tuple[Channel, Channel, Channel]:
        """Advance by dt; return the three channels' (chi, chi', phi)."""

    def channel_states(self, meas: Measurement) -> Tuple[float, float, float]:
        """Return chi_2, chi_3, chi_5 at a reset."""


class TimeTransformation(Protocol):
    """mu(t) of (4) (``transformation.Transformation``), or mu = 1 for the baselines."""

    mu_max: float

    def jet(self, t: float) -> Jet:
        """Return (mu, mu', mu'', mu''') at t."""
