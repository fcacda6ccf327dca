# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The time-varying transformation mu(t) of (4), capped as in (34).

The paper prints the design constant as "t"; it is a constant tau > 0:
mu(t) = (1 + exp(-t/tau)) / (2 exp(-t/tau)) = (exp(t/tau) + 1) / 2, so
mu(0) = 1 and mu'/mu lies in [1/(2 tau), 1/tau).  (34) freezes mu at
mu_max = mu(delta_t) for t > delta_t; without it exp(t/tau) overflows a double
once t/tau exceeds about 709.
"""

import math

from eha_control.control.interfaces import Jet


class Transformation:
    """mu(t) and its derivatives, t measured from the controller's start."""

    def __init__(self, tau: float, delta_t: float):
        if not tau > 0.0:
            raise ValueError(f'tau = {tau} must be > 0')
        if not delta_t > 0.0:
            raise ValueError(f'delta_t = {delta_t} must be > 0')
        if delta_t / tau > 700.0:
            raise ValueError(f'delta_t / tau = {delta_t / tau:.4g} must be <= 700 '
                             '(exp overflows a double)')
        self.tau = tau
        self.delta_t = delta_t
        self.mu_max = 0.5 * (math.exp(delta_t / tau) + 1.0)

    def jet(self, t: float) -> Jet:
        """Return (mu, mu', mu'', mu''') at t (zero derivatives after the cap)."""
        if t > self.delta_t:
            return (self.mu_max, 0.0, 0.0, 0.0)
        e = 0.5 * math.exp(max(t, 0.0) / self.tau)
        k = 1.0 / self.tau
        return (e + 0.5, e * k, e * k * k, e * k * k * k)

    def mu(self, t: float) -> float:
        """Return the value of the transformation at t."""
        return self.jet(t)[0]
