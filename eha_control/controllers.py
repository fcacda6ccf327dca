# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Controllers with one small step API shared by the ROS node and the simulator.

``make_controller(params)`` validates a flat parameter dict and returns a
``Controller``: ``reset(meas)`` at activation, ``step(meas) -> u`` every sample
(integrating with the measured dt), ``internals()`` for the state topic.

* ``ftdotc``: FTDO (16)-(17) + FT-DOTC law (22)-(24).
* ``lemma1``: the backstepping law with known bounds k_i (8)-(14), no observer.
"""

import math
import time
from typing import Dict, Optional

from eha_control.law import BacksteppingLaw, ChainGains
from eha_control.model import NominalModel
from eha_control.observer import (FilteredFrontEnd, Ftdo, FtdoChannelGains,
                                  FullStateFrontEnd, VelocityObserver)
from eha_control.params import (DEFAULT_PARAMS, load_params_file, merged,  # noqa: F401
                                ParameterError, validate)
from eha_control.reference import make_reference
from eha_control.signals import Measurement
from eha_control.transformation import Transformation


class Controller:
    """FT-DOTC or Lemma 1 backstepping around the nominal model (2)."""

    safe_command = 0.0

    def __init__(self, params: Dict[str, object]):
        self.params = params
        self.name = str(params['controller'])
        self.model = NominalModel.from_params(params)
        self.u_max = float(params['u_max'])
        self.dt_nominal = 1.0 / float(params['rate_hz'])
        self.full_state = params['mode'] == 'full_state'
        self.use_ftdo = self.name == 'ftdotc'
        g = {k.split('.', 1)[1]: float(v) for k, v in params.items()
             if k.startswith('gains.')}
        if not self.use_ftdo:   # Lemma 1: rho_i = k_i sgn(sigma_i)
            for i in (2, 3, 5):
                g[f'theta{i}'] = float(params[f'bounds.k{i}'])
                g[f'phi{i}'] = float(params[f'bounds.phi{i}'])
        self.transformation = Transformation(g.pop('tau'), g.pop('delta_t'))
        self.law = BacksteppingLaw(self.model, ChainGains(
            literal=params['robust_form'] == 'literal', **g))
        self.reference = make_reference(params)
        self.ftdo = Ftdo(int(params['observer.p']), int(params['observer.q']), tuple(
            FtdoChannelGains(float(params[f'observer.beta{i}']),
                             float(params[f'observer.lambda{i}']),
                             float(params[f'observer.kappa{i}'])) for i in (2, 3, 5)))
        if self.full_state:
            self.front_end = FullStateFrontEnd(self.model)
        else:
            self.front_end = FilteredFrontEnd(self.model, float(params['observer.filter_omega']))
        omega_pos = params['observer.omega_pos' if self.use_ftdo else 'bounds.omega_pos']
        self.velocity_observer = VelocityObserver(
            self.model, float(omega_pos), float(params['observer.omega_spool']))
        self.t0: Optional[float] = None
        self._internals: Dict[str, float] = {}

    def reset(self, meas: Measurement) -> None:
        """Start the observer from the current measurements; time origin = meas.t."""
        if not meas.is_sound():
            raise ValueError(f'cannot reset the controller from an unsound measurement {meas}')
        self.t0 = meas.t
        self.t_prev = meas.t
        self.u_prev = self.safe_command
        self.front_end.reset(meas, self.u_prev)
        self.ftdo.reset(self.front_end.channel_states(meas))
        self.velocity_observer.reset(meas.y, meas.spool, meas.p_load)
        self.law.reset()
        # matrix exponentials for the nominal period, before the loop is timed
        for f in (getattr(self.front_end, 'svf', None), self.law.dz_filter):
            if f is not None:
                f.prepare(self.dt_nominal)
        self._internals = {}

    def step(self, meas: Measurement) -> float:
        """Return the saturated valve command for this sample (volts)."""
        start = time.perf_counter()
        if self.t0 is None:
            self.reset(meas)
        dt = meas.t - self.t_prev
        if not dt > 0.0:
            dt = self.dt_nominal    # first sample after reset, or a repeated stamp
        channels = self.front_end.update(meas, self.u_prev, dt)
        if self.use_ftdo:
            dhat = self.ftdo.update(channels, dt)
        else:
            dhat = (0.0, 0.0, 0.0)
        if self.full_state:
            x2, x5 = meas.velocity, meas.spool_rate
        else:
            x2, x5 = self.velocity_observer.update(meas, self.u_prev, dhat, dt)
        t = meas.t - self.t0
        mu = self.transformation.jet(t)
        ref = self.reference.jet(t)
        x = (meas.y, x2, meas.p_load, meas.spool, x5)
        u_unsat = self.law.compute(x, dhat, mu, ref, dt)
        if math.isfinite(u_unsat):
            u = min(max(u_unsat, -self.u_max), self.u_max)
        else:
            u = self.safe_command
        self.t_prev = meas.t
        self.u_prev = u
        self._internals = {
            'y_ref': ref[0], 'v_ref': ref[1], 'e1': meas.y - ref[0], 'e2': x2 - ref[1],
            'mu': mu[0], 'd2_hat': dhat[0], 'd3_hat': dhat[1], 'd5_hat': dhat[2],
            'v_hat': x2, 'spool_rate_hat': x5, 'u_unsat': u_unsat, 'period': dt,
            'compute_time': time.perf_counter() - start,
        }
        return u

    def command_applied(self, u: float) -> None:
        """
        Tell the observer which command really reached the valve this step.

        The FTDO's spool channel integrates k_e omega^2 u; when the valve gets
        something other than the returned command (open-loop tests, a driver
        that clips further), call this after ``step``.
        """
        if math.isfinite(u):
            self.u_prev = u

    def internals(self) -> Dict[str, float]:
        """Return the latest reference, errors, mu, estimates and timing."""
        return dict(self._internals)


def make_controller(params: Optional[Dict[str, object]] = None) -> Controller:
    """Validate ``params`` (merged over DEFAULT_PARAMS) and build the controller."""
    full = validate(merged(params))
    return Controller(full)
