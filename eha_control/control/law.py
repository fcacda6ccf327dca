# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
The backstepping chain of Lemma 1 (8)-(14) and its FT-DOTC form (22)-(24).

One implementation serves both: the robust term of each stage i = 2, 3, 5 is
rho_i = dhat_i + theta_i * tanh(sigma_i / phi_i) (compensation form), with
dhat_i = 0 and theta_i = k_i for Lemma 1, or the paper's literal
rho_i = (dhat_i + theta_i) * tanh(sigma_i / phi_i).  docs/derivation.md derives
every line; equation numbers refer to the paper.

All virtual controls are time jets (eha_control.control.jets), so their time
derivatives are exact along the disturbance-corrected nominal model
dx/dt = f(x) + Delta_hat (Delta_hat held constant over the step).
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, Optional, Tuple

from eha_control.control import jets as J
from eha_control.control.filters import CommandFilter
from eha_control.control.jets import Jet
from eha_control.control.model import NominalModel, reduce_frozen, State
from eha_control.control.signals import TANH

StateJets = Tuple[Jet, Jet, Jet, Jet, Jet]      # X1 .. X4 and G = c_g h(x3)


@dataclass(frozen=True)
class ChainGains:
    """Gains of the backstepping chain (names as in the paper where it has them)."""

    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    theta2: float     # robust gain: k_i (Lemma 1) or Theta_bar_i (FT-DOTC)
    theta3: float
    theta5: float
    phi2: float       # boundary layers of the smooth sign, in units of sigma_i
    phi3: float
    phi5: float
    c23: float        # weights of the cross-coupling cancellations (see derivation)
    c34: float
    c45: float
    dz_width: float = 0.01  # smoothing width of the dead-zone inverse (v_e units)
    dz_filter_omega: float = 300.0   # rad/s, command filter of the dead-zone offset
    literal: bool = False   # (dhat + theta) * sgn instead of dhat + theta * sgn
    kv_cancel: float = 1.0  # fraction of the hydraulic velocity term k_v s2 the law cancels

    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]:
        return reduce_frozen(self)


class BacksteppingLaw:
    """Computes u from the state estimate, Delta_hat, mu(t) and the reference."""

    def __init__(self, model: NominalModel, gains: ChainGains):
        self.model = model
        self.retune(gains)
        self.last: Dict[str, float] = {}
        has_dz = model.deadzone_pos > 0.0 or model.deadzone_neg > 0.0
        self.dz_filter = CommandFilter(gains.dz_filter_omega) if has_dz else None

    def retune(self, gains: ChainGains) -> None:
        """
        Use ``gains`` from the next ``compute`` on (a live change: bumpless).

        The law keeps no state that depends on its gains but the dead-zone
        filter, whose bandwidth is not retuned (a reconfigure changes it).
        """
        current: Optional[ChainGains] = getattr(self, 'g', None)
        if current is not None and gains.dz_filter_omega != current.dz_filter_omega:
            raise ValueError('gains.dz_filter_omega changes only with a reconfigure')
        self.g = gains
        # Phi_2 = (m/A_P) [R - k1 e1 - k2 e2 - rho_2]: (8) after mu cancels.
        self.k1 = 1.0 + gains.a1 * (gains.a2 + self.model.b / self.model.m)
        self.k2 = gains.a1 + gains.a2

    def reset(self) -> None:
        """Forget the dead-zone filter state (at controller activation)."""
        if self.dz_filter is not None:
            self.dz_filter.reset(0.0)

    def _robust(self, dhat: float, theta: float, sigma: Jet, phi: float) -> Jet:
        sg = J.tanh(J.scale(1.0 / phi, sigma))
        if self.g.literal:
            return J.scale(dhat + theta, sg)
        return J.add(J.const(dhat), J.scale(theta, sg))

    def _deadzone_offset(self, z: float) -> float:
        """
        Spool offset that makes the effective opening z: dz sgn(z), smoothed.

        c1 tanh(z/w) + c2 tanh(z/w)^2 is dz_pos for z >> w and -dz_neg for
        z << -w.  It jumps by dz_pos + dz_neg where the flow reverses, so it is
        passed through a command filter before it enters Phi_3 (its analytic
        derivatives would be impulses; see docs/derivation.md, "Dead zone").
        """
        m = self.model
        t = TANH(z / self.g.dz_width)
        return (0.5 * (m.deadzone_pos + m.deadzone_neg) * t
                + 0.5 * (m.deadzone_pos - m.deadzone_neg) * t * t)

    def state_jets(self, x: State, dhat: Tuple[float, float, float]) -> StateJets:
        """Jets of x1..x4 along dx/dt = f(x) + Delta_hat (no u needed up to these orders)."""
        m = self.model
        x1, x2, x3, x4, x5 = x
        d2, d3, _ = dhat
        bm, am = m.b / m.m, m.A_p / m.m
        h = m.orifice_root(x3)
        sgn3 = 1.0 if x3 >= 0.0 else -1.0
        # derivatives of h(x3) = sqrt(P_s - |x3|) with respect to x3
        hd: Jet = (h, -sgn3 / (2.0 * h), -1.0 / (4.0 * math.pow(h, 3.0)),
                   -3.0 * sgn3 / (8.0 * math.pow(h, 5.0)))
        x2d1 = -bm * x2 + am * x3 + d2
        z4 = m.opening(x4)
        x3d1 = -m.k_v * x2 + m.c_g * h * z4 + d3
        x2d2 = -bm * x2d1 + am * x3d1
        x3d2 = -m.k_v * x2d1 + m.c_g * (hd[1] * x3d1 * z4 + h * m.opening_slope(x4) * x5)
        x2d3 = -bm * x2d2 + am * x3d2
        X1: Jet = (x1, x2, x2d1, x2d2)
        X2: Jet = (x2, x2d1, x2d2, x2d3)
        X3: Jet = (x3, x3d1, x3d2, J.NAN)
        X4: Jet = (x4, x5, J.NAN, J.NAN)
        G = J.scale(m.c_g, J.compose(hd, X3))
        return X1, X2, X3, X4, G

    def compute(self, x: State, dhat: Tuple[float, float, float], mu: Jet,
                ref: Tuple[float, ...], dt: float, zeta: float = 0.0) -> float:
        """Return the unsaturated valve command u of (14)/(22); fills ``self.last``."""
        m, g = self.model, self.g
        am = m.A_p / m.m
        X1, X2, X3, X4, G = self.state_jets(x, dhat)
        # Step 1-2: e1, e2 and s2 = e2 + a1 e1 (so E1 = mu e1, E2~ = mu s2).
        yd: Jet = (ref[0], ref[1], ref[2], ref[3])
        vd: Jet = (ref[1], ref[2], ref[3], ref[4])
        ad: Jet = (ref[2], ref[3], ref[4], ref[5])
        e1 = J.sub(X1, yd)
        e2 = J.sub(X2, vd)
        s2 = J.axpy(e2, g.a1, e1)
        E2t = J.mul(mu, s2)
        R = J.axpy(ad, m.b / m.m, vd)
        rho2 = self._robust(dhat[0], g.theta2, E2t, g.phi2)
        phi2 = J.axpy(J.axpy(J.axpy(R, -self.k1, e1), -self.k2, e2), -1.0, rho2)
        phi2 = J.scale(m.m / m.A_p, phi2)
        # Step 3: x3~ = x3 - Phi_2; Phi_3 = x4 design of (10)/(24).
        x3t = J.sub(X3, phi2)
        rho3 = self._robust(dhat[1], g.theta3, x3t, g.phi3)
        cross23 = J.scale(g.c23 * am * g.kv_cancel, J.mul(mu, E2t))   # c23 mu (A_P/m) E2~
        # k_v x2 = k_v (x2 - s2) + k_v s2: the first part is reference and position
        # only; the second is the hydraulic coupling, kept (kv_cancel = 0) or cancelled
        num3 = J.scale(m.k_v, X2)
        num3 = J.axpy(num3, -m.k_v * (1.0 - g.kv_cancel), s2)
        num3 = J.axpy(num3, 1.0, J.shift(phi2))
        num3 = J.axpy(num3, -1.0, cross23)
        num3 = J.axpy(num3, -g.a3, x3t)
        num3 = J.axpy(num3, -1.0, rho3)
        opening = J.div(num3, G)          # the effective opening the flow needs
        if self.dz_filter is None:        # the paper's nominal model (2): Phi_3 = opening
            phi3 = opening
        else:
            dz = self.dz_filter.update(self._deadzone_offset(opening[0]), dt)
            phi3 = J.add(opening, (dz[0], dz[1], dz[2], J.NAN))
        # Step 4: x4~ = x4 - Phi_3; Phi_4 = x5 design of (12).
        x4t = J.sub(X4, phi3)
        phi4 = J.axpy(J.axpy(J.shift(phi3), -g.c34, J.mul(G, x3t)), -g.a4, x4t)
        # Step 5: x5~ = x5 - Phi_4; u of (14)/(22).
        x5 = x[4]
        x5t = x5 - phi4[0]
        # with saturation, the last stage regulates x5~ - zeta (anti-windup state)
        x5t_aw = x5t - zeta
        sg5 = TANH(x5t_aw / g.phi5)
        rho5 = (dhat[2] + g.theta5) * sg5 if g.literal else dhat[2] + g.theta5 * sg5
        w2 = m.omega_v * m.omega_v
        u = (-g.c45 * x4t[0] + w2 * x[3] + 2.0 * m.zeta_v * m.omega_v * x5 + phi4[1]
             - g.a5 * x5t_aw - rho5) / (m.k_e * w2)
        self.last = {
            'e1': e1[0], 'e2': e2[0], 'E1': mu[0] * e1[0], 'E2t': E2t[0],
            'x3t': x3t[0], 'x4t': x4t[0], 'x5t': x5t,
            'phi2': phi2[0], 'phi3': phi3[0], 'phi4': phi4[0],
            'dphi2': phi2[1], 'dphi3': phi3[1], 'dphi4': phi4[1],
        }
        return u
