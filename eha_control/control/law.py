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
from eha_control.control.fields import (above, at_least, at_most, below_nyquist, LAYER, LIVE,
                                        param, Rule, within, within_model)
from eha_control.control.filters import CommandFilter
from eha_control.control.jets import Jet
from eha_control.control.model import NominalModel, reduce_frozen, State
from eha_control.control.signals import TANH

StateJets = Tuple[Jet, Jet, Jet, Jet, Jet]      # X1 .. X4 and G = c_g h(x3)


def _gain(name: str, default: float, unit: str, description: str, *rules: Rule,
          search=None):
    return param(default, unit, description, above(0.0, f'{name} > 0 (36)'), *rules,
                 change=LIVE, search=search, scaled=True)


def _over_tau(name: str, minus_b_m: bool = False) -> Rule:
    """(36): a1 > 1/tau, a2 > 1/tau - b/m."""
    def bound(p):
        return 1.0 / p['gains.tau'] - (p['model.b'] / p['model.m'] if minus_b_m else 0.0)
    expr = '1/tau - b/m' if minus_b_m else '1/tau'
    return Rule(lambda v, p: v > bound(p), lambda p: f'{name} > {expr} = {bound(p):.6g} (36)',
                uses=('gains.tau', 'model.b', 'model.m'))


_THETA = 'Theta_bar_i > alpha_i^-1(sigma_i) > 0 (Theorem 2)'
_WEIGHT = 'cross-coupling weight must be > 0 (a Lyapunov weight)'


@dataclass(frozen=True)
class ChainGains:
    """Transformation (4)/(34) and the backstepping chain (8)-(14), (22)-(24); rules (36)."""

    tau: float = param(0.0, 's', 'time constant of mu(t) (4): the constant printed as "t" '
                       'in (4), (34), (36)',
                       above(0.0, 'tau > 0 (the constant printed as "t" in (4))'), scaled=True)
    delta_t: float = param(
        0.0, 's', 'mu(t) is held at mu(delta_t) after delta_t (34)',
        above(0.0, 'delta_t > 0 (34)'),
        Rule(lambda v, p: v / p['gains.tau'] <= 700.0,
             lambda p: f'delta_t / tau <= 700 so mu_max fits a double (tau = {p["gains.tau"]})',
             uses=('gains.tau',)), scaled=True)
    a1: float = param(0.0, '1/s', 'position stage: Phi_1 = -a1 E1', _over_tau('a1'),
                      at_most('w_h'), change=LIVE, search=(0.0, 200.0), scaled=True)
    a2: float = _gain('a2', 0.0, '1/s', 'velocity stage (8)', _over_tau('a2', True),
                      at_most('half_rate'), search=(0.0, 400.0))
    a3: float = _gain(
        'a3', 29.7, '1/s', 'pressure stage (10)/(24)',
        Rule(lambda v, p: p['gains.kv_cancel'] >= 1.0 or v > 1.0 / p['gains.tau'],
             lambda p: f'a3 > 1/tau = {1.0 / p["gains.tau"]:.6g} when the hydraulic coupling '
                       'is kept (kv_cancel < 1; docs/derivation.md 10.2)',
             uses=('gains.kv_cancel', 'gains.tau')), at_most('nyquist'), search=(20.0, 1500.0))
    a4: float = _gain('a4', 0.0, '1/s', 'spool position stage (12)', at_most('nyquist'),
                      search=(30.0, 2500.0))
    a5: float = _gain('a5', 0.0, '1/s', 'spool rate stage (14)/(22)', at_most('nyquist'),
                      search=(40.0, 3000.0))
    theta2: float = param(0.0, 'm/s^2', 'robust gain Theta_bar_2 of the velocity stage (22)',
                          above(0.0, _THETA), at_most('acc'), change=LIVE, scaled=True)
    theta3: float = param(0.0, 'Pa/s', 'robust gain Theta_bar_3 of the pressure stage (24)',
                          above(0.0, _THETA), at_most('p_rate'), change=LIVE, scaled=True)
    theta5: float = param(0.0, '1/s^2', 'robust gain Theta_bar_5 of the spool stage (22)',
                          above(0.0, _THETA), at_most('s_acc'), change=LIVE, scaled=True)
    phi2: float = param(0.0, 'm/s', 'boundary layer of tanh(E2~/phi2), the smooth sgn (G8)',
                        above(0.0, LAYER), at_most('speed'), change=LIVE, scaled=True)
    phi3: float = param(0.0, 'Pa', 'boundary layer of tanh(x3~/phi3)', above(0.0, LAYER),
                        at_most('pressure'), change=LIVE, scaled=True)
    phi5: float = param(0.0, '1/s', 'boundary layer of tanh(x5~/phi5)', above(0.0, LAYER),
                        at_most('s_rate'), change=LIVE, scaled=True)
    c23: float = param(0.0, '', 'Lyapunov weight of the pressure stage (derivation G7)',
                       above(0.0, _WEIGHT), within_model('gains.c23'), change=LIVE,
                       scaled=True)
    c34: float = param(0.0, '', 'Lyapunov weight of the spool position stage (G7)',
                       above(0.0, _WEIGHT), within_model('gains.c34'), change=LIVE,
                       scaled=True)
    c45: float = param(0.0, '', 'Lyapunov weight of the spool rate stage (G7)',
                       above(0.0, _WEIGHT), within_model('gains.c45'), change=LIVE,
                       scaled=True)
    antiwindup: float = param(0.0, '1/s', 'rate of the anti-windup state zeta (0 = off; '
                              'derivation 5a)',
                              at_least(0.0, 'anti-windup rate must be >= 0 (0 = off)'),
                              at_most('nyquist'), change=LIVE)
    dz_width: float = param(0.0, 'v_e', 'smoothing width of the dead-zone inverse '
                            '(derivation 6)',
                            above(0.0, 'smoothing width of the dead-zone inverse > 0'),
                            at_most('opening'), change=LIVE, scaled=True)
    dz_filter_omega: float = param(0.0, 'rad/s', 'bandwidth of the command filter of the '
                                   'dead-zone offset', above(0.0), below_nyquist(), scaled=True)
    kv_cancel: float = param(0.0, '', 'share of the hydraulic coupling k_v s2 the law cancels '
                             "(1 = the paper's chain; derivation 10.2)",
                             within(0.0, 1.0, 'share of the hydraulic coupling cancelled: '
                                    '0 <= kv_cancel <= 1'), change=LIVE)

    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]:
        return reduce_frozen(self)


class BacksteppingLaw:
    """Computes u from the state estimate, Delta_hat, mu(t) and the reference."""

    def __init__(self, model: NominalModel, gains: ChainGains, literal: bool = False):
        self.model = model
        self.literal = literal      # control.robust_form: literal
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
        if self.literal:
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
        rho5 = (dhat[2] + g.theta5) * sg5 if self.literal else dhat[2] + g.theta5 * sg5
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
