# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
Estimate the nominal model (2) and the rig's friction, dead zone and bias from bags.

Three sub-models, each fitted where it is identifiable (docs/identification.md):

* spool: v_e'' = -w^2 v_e - 2 zeta w v_e' + w^2 (k_e u(t - d) + v_e0), an
  output-error fit of the simulated v_e to the measured one, driven by the
  recorded u (exact ZOH discretisation; the delay d in whole samples is chosen
  by the fit);
* flow: A_P y' = k_q(+/-) dz(v_e) sqrt(P_s - |P_L|) - V0/(2 beta_e) P_L', an
  equation-error fit on Savitzky-Golay (zero-phase) filtered signals, the
  nonlinearity applied to the raw samples before the filter;
* force: m y'' = A_P P_L - b y' - F_f(y'), equation error as above (the
  initial guess), then an output-error refinement of flow and force together:
  y and P_L simulated over short windows from the measured v_e (multiple
  shooting), which is where the hydraulic resonance makes m and beta_e
  identifiable.

Every fit is scipy.optimize.least_squares with bounds and a robust loss; a
parameter's 1-sigma uncertainty is sqrt(diag((J^T J)^-1)) times the residual's
standard deviation, inflated for the residual's autocorrelation.  A parameter
whose data do not determine it (too few samples, or a relative uncertainty
above its limit) keeps its prior and is flagged with the reason.  The
estimates are ratios to the prior inside the optimiser, so every parameter
is of order one.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
from scipy.integrate import cumulative_simpson as INTEGRAL
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter, lfilter_zi, savgol_filter, ss2tf

from eha_control.identification.data import Record

WINDOW = 31              # samples: Savitzky-Golay window of the equation-error fits
POLY = 3                 # its polynomial order
SPOOL_SETTLE = 60        # samples of each piece not compared (the spool's start)
MAX_DELAY = 4            # samples of command delay the spool fit tries
OE_WINDOW = 300          # samples per output-error window (multiple shooting)
OE_BURN_IN = 20          # samples at a window's start not compared
OE_WINDOWS = 90          # at most this many windows (evenly spread)
SUBSTEPS = 2             # RK4 steps per sample in the simulations
MIN_OPEN_SAMPLES = 500   # samples with the valve open one way to fit its flow gain
MIN_MOVING = 500         # samples with |v| > V_STILL for the friction fit
V_STILL = 1e-3           # m/s: below this the piston may stick (static friction: no model)
# relative 1-sigma above which an estimate is refused (prior kept, flagged)
MAX_RELATIVE = {'default': 0.1, 'deadzone_pos': 0.3, 'deadzone_neg': 0.3, 'coulomb': 0.3,
                'breakaway': 0.3, 'b': 0.3}
BIAS_MAX_SIGMA = 0.02    # v_e units: the bias is absolute, not relative


@dataclass
class Estimate:
    """One identified parameter: value, 1-sigma, and whether the data determined it."""

    name: str
    value: float
    sigma: float
    prior: float
    unit: str
    identified: bool = True
    why: str = ''             # why it was not identified (then value = prior)
    source: str = ''          # which fit


@dataclass
class Identification:
    """The result of :func:`identify`."""

    estimates: Dict[str, Estimate]
    delay: int                         # samples of command delay (spool fit)
    noise: Dict[str, float]            # sensor noise standard deviation per signal
    quality: Dict[str, Dict[str, float]]   # {'one_step': {...}, 'free_run': {...}} NRMSE
    report: List[str] = field(default_factory=list)
    records: List[Record] = field(default_factory=list)
    held_out: Optional[Dict[str, np.ndarray]] = None   # for the plot: t, measured, simulated

    def value(self, name: str) -> float:
        """Return the estimate of ``name`` (the prior where not identified)."""
        return self.estimates[name].value


# -- helpers ------------------------------------------------------------------

def dead_zone(x: np.ndarray, pos: float, neg: float) -> np.ndarray:
    """Vectorised ``control.model.dead_zone``."""
    return np.where(x > pos, x - pos, np.where(x < -neg, x + neg, 0.0))


def friction_shapes(v: np.ndarray, v_stribeck: float, v_smooth: float):
    """Return the regressors of Coulomb and breakaway in eha_sim's friction_force."""
    s = np.tanh(v / v_smooth)
    e = np.exp(-(v / v_stribeck) ** 2)
    return s * (1.0 - e), s * e


def _sg(x: np.ndarray, dt: float, deriv: int = 0, window: int = WINDOW) -> np.ndarray:
    return savgol_filter(x, window, POLY, deriv=deriv, delta=dt, mode='interp')


def _correlation_factor(r: np.ndarray, max_lag: int = 2 * WINDOW) -> float:
    """1 + 2 sum of the residual's autocorrelation: how many samples count as one."""
    r = r - r.mean()
    var = float(r @ r)
    if var <= 0.0 or len(r) < 4 * max_lag:
        return 1.0
    rho = [float(r[:-k] @ r[k:]) / var for k in range(1, max_lag + 1)]
    total = 0.0
    for value in rho:          # up to the first non-positive lag (Geyer's initial sequence)
        if value <= 0.0:
            break
        total += value
    return 1.0 + 2.0 * total


def _sigmas(sol, residual_for_corr: np.ndarray) -> np.ndarray:
    """1-sigma of each (ratio) parameter from the Jacobian at the solution."""
    J = sol.jac
    dof = max(1, J.shape[0] - J.shape[1])
    s2 = float(residual_for_corr @ residual_for_corr) / dof
    try:
        cov = np.linalg.pinv(J.T @ J) * s2 * _correlation_factor(residual_for_corr)
    except np.linalg.LinAlgError:
        return np.full(J.shape[1], math.inf)
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def _robust_scale(r: np.ndarray) -> float:
    """1.4826 median absolute deviation: the residual scale of the robust loss."""
    mad = float(np.median(np.abs(r - np.median(r)))) * 1.4826
    return mad if mad > 0.0 else float(np.std(r)) or 1.0


def _split(records: Sequence[Record], holdout: float):
    """Yield (record, start, end, part) pieces: 'fit' for the first 1 - holdout of each bag."""
    for rec in records:
        cut = int(round(len(rec.t) * (1.0 - holdout)))
        for a, b in rec.pieces:
            for lo, hi, part in ((a, min(b, cut), 'fit'), (max(a, cut), b, 'held_out')):
                if hi - lo >= 2 * WINDOW + 2:
                    yield rec, lo, hi, part


# -- spool ----------------------------------------------------------------------

def spool_filter(omega: float, zeta: float, dt: float):
    """Return (b, a) of the exact ZOH discretisation of w^2 / (s^2 + 2 zeta w s + w^2)."""
    A = np.array([[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]])
    B = np.array([[0.0], [omega * omega]])
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2:] = A, B
    E = expm(M * dt)
    b, a = ss2tf(E[:2, :2], E[:2, 2:], np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    return b[0], a


def simulate_spool(u: np.ndarray, ve0: float, omega: float, zeta: float, k_e: float,
                   bias: float, delay: int, dt: float) -> np.ndarray:
    """Simulate v_e of one piece from its commands, starting at rest at ve0."""
    w = k_e * (np.concatenate((np.full(delay, u[0]), u[:len(u) - delay])) if delay else u) + bias
    b, a = spool_filter(omega, zeta, dt)
    return lfilter(b, a, w, zi=lfilter_zi(b, a) * ve0)[0]


def fit_spool(pieces, prior: Dict[str, float], dt: float, fixed=(),
              delays: Sequence[int] = tuple(range(MAX_DELAY + 1))):
    """
    Output-error fit of (omega_v, zeta_v, k_e, bias) and the command delay.

    The names in ``fixed`` stay at their prior (sigma 0); the delay is the
    first of ``delays`` past which the cost grows.
    """
    names = ('omega_v', 'zeta_v', 'k_e', 'bias')
    x0 = np.array([prior['omega_v'], prior['zeta_v'], prior['k_e'], prior.get('bias', 0.0)])
    scale = np.array([x0[0], x0[1], x0[2], 0.1])
    free = np.array([n not in fixed for n in names])
    lower = np.array([0.2, 0.05, 0.1, -1.0 / 0.1])[free]
    upper = np.array([5.0, 20.0, 10.0, 1.0 / 0.1])[free]
    theta_all = x0 / scale

    def residual(theta, delay):
        full = theta_all.copy()
        full[free] = theta
        w, z, ke, bias = full * scale
        out = []
        for rec, lo, hi in pieces:
            sim = simulate_spool(rec.u[lo:hi], rec.spool[lo], w, z, ke, bias, delay, dt)
            keep = rec.valid[lo:hi].copy()
            keep[:SPOOL_SETTLE] = False
            out.append((sim - rec.spool[lo:hi])[keep])
        return np.concatenate(out)

    start = np.clip(theta_all[free], lower, upper)
    best = None
    for delay in delays:
        f_scale = _robust_scale(residual(start, delay))
        sol = least_squares(residual, start, args=(delay,), bounds=(lower, upper),
                            loss='soft_l1', f_scale=f_scale, x_scale='jac')
        if best is not None and sol.cost >= best[0].cost:
            break               # the cost is unimodal in the delay: past its minimum
        best = (sol, delay)
    assert best is not None
    sol, delay = best
    r = residual(sol.x, delay)
    value, sigma = x0.copy(), np.zeros(4)
    value[free] = sol.x * scale[free]
    sigma[free] = _sigmas(sol, r) * scale[free]
    return dict(zip(names, value)), dict(zip(names, sigma)), delay, r


# -- flow and force: equation error ------------------------------------------------

def _filtered(rec: Record, lo: int, hi: int, dt: float, prior: Dict[str, float]):
    """Savitzky-Golay signals of one piece (edges cut off) and its valid mask."""
    y, p, ve = rec.y[lo:hi], rec.p_load[lo:hi], rec.spool[lo:hi]
    h = WINDOW // 2
    keep = rec.valid[lo:hi].copy()
    keep[:h], keep[-h:] = False, False
    root = np.sqrt(np.maximum(prior['P_s'] - np.abs(p), 0.0))
    return {'y': _sg(y, dt), 'v': _sg(y, dt, 1), 'a': _sg(y, dt, 2, 4 * WINDOW + 1),
            'p': _sg(p, dt), 'p_dot': _sg(p, dt, 1), 've_raw': ve, 'root_raw': root,
            'keep': keep}


def _flow_residual(theta, segs, prior, scale, dt):
    kp, kn, dzp, dzn, c = theta * scale
    out = []
    for s in segs:
        ve = s['ve_raw']
        opening = dead_zone(ve, dzp, dzn)
        q = np.where(opening > 0.0, kp, kn) * opening * s['root_raw']
        # the flow's integral through the same derivative filter as y and P_L: one
        # filter for every term (a smoother of q would not match the derivative
        # filter near the hydraulic resonance)
        r = prior['A_p'] * s['v'] - _sg(INTEGRAL(q, dx=dt, initial=0.0), dt, 1) + c * s['p_dot']
        out.append(r[s['keep']])
    return np.concatenate(out)


def fit_flow(segs, prior, dt):
    """Equation error of the pressure (continuity) equation: k_q per direction, dead zone, beta."""
    c0 = prior['V0'] / (2.0 * prior['beta_e'])
    scale = np.array([prior['k_q'], prior['k_q'], max(prior['deadzone_pos'], 0.05),
                      max(prior['deadzone_neg'], 0.05), c0])
    lower = np.array([0.1, 0.1, 0.0, 0.0, 0.05])
    upper = np.array([10.0, 10.0, 10.0, 10.0, 20.0])
    start = np.clip(np.array([1.0, 1.0, prior['deadzone_pos'] / scale[2],
                              prior['deadzone_neg'] / scale[3], 1.0]), lower, upper)
    f = _robust_scale(_flow_residual(start, segs, prior, scale, dt))
    sol = least_squares(_flow_residual, start, args=(segs, prior, scale, dt),
                        bounds=(lower, upper), loss='soft_l1', f_scale=f, x_scale='jac')
    r = _flow_residual(sol.x, segs, prior, scale, dt)
    return sol.x * scale, _sigmas(sol, r) * scale


def fit_force(segs, prior, friction, dt):
    """Equation error of the force balance: m, b, Coulomb, breakaway (|v| > V_STILL only)."""
    rows, rhs = [], []
    for s in segs:
        moving = s['keep'] & (np.abs(s['v']) > V_STILL)
        g1, g2 = friction_shapes(s['v'], friction['v_stribeck'], friction['v_smooth'])
        rows.append(np.column_stack([s['a'], s['v'], g1, g2])[moving])
        rhs.append(prior['A_p'] * s['p'][moving])
    X, Y = np.concatenate(rows), np.concatenate(rhs)
    scale = np.array([prior['m'], prior['b'], friction['coulomb'], friction['breakaway']])
    scale = np.where(scale > 0.0, scale, 1.0)
    Xs = X * scale

    def residual(theta):
        return Xs @ theta - Y

    f = _robust_scale(residual(np.ones(4)))
    sol = least_squares(residual, np.ones(4), bounds=(np.full(4, 0.0), np.full(4, 20.0)),
                        loss='soft_l1', f_scale=f, x_scale='jac')
    r = residual(sol.x)
    return sol.x * scale, _sigmas(sol, r) * scale, len(Y)


# -- the identified model, simulated ------------------------------------------------

@dataclass(frozen=True)
class RigModel:
    """The model eha identify fits, as plain numbers: (2) plus friction, dead zone, bias."""

    m: float
    A_p: float
    C: float                 # V0 / (2 beta_e), m^3/Pa
    P_s: float
    b: float
    coulomb: float
    breakaway: float
    v_stribeck: float
    v_smooth: float
    k_q_pos: float
    k_q_neg: float
    deadzone_pos: float
    deadzone_neg: float
    omega_v: float
    zeta_v: float
    k_e: float
    bias: float

    def rates(self, v, p, ve, vd, u):
        """Return dv/dt, dP_L/dt, dv_e'/dt (arrays) for command u and spool v_e."""
        fr = friction_shapes(v, self.v_stribeck, self.v_smooth)
        force = self.A_p * p - self.b * v - self.coulomb * fr[0] - self.breakaway * fr[1]
        opening = dead_zone(ve, self.deadzone_pos, self.deadzone_neg)
        q = np.where(opening > 0.0, self.k_q_pos, self.k_q_neg) * opening * np.sqrt(
            np.maximum(self.P_s - np.abs(p), 0.0))
        w2 = self.omega_v * self.omega_v
        return (force / self.m, (q - self.A_p * v) / self.C,
                -w2 * ve - 2.0 * self.zeta_v * self.omega_v * vd + w2 * (self.k_e * u + self.bias))


def simulate(model: RigModel, x0: np.ndarray, u: np.ndarray, dt: float,
             spool: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Simulate windows of samples in parallel (RK4, SUBSTEPS per sample, u held).

    x0: (n, 5) initial (y, v, P_L, v_e, v_e'); u: (n, L) commands in force; with
    ``spool`` (n, L) the measured v_e drives the hydraulics instead of the
    simulated spool (linear between samples).  Returns (n, L, 3): y, P_L, v_e.
    """
    n, L = u.shape
    out = np.empty((n, L, 3))
    y, v, p, ve, vd = (x0[:, i].astype(float) for i in range(5))
    h = dt / SUBSTEPS
    for k in range(L):
        out[:, k, 0], out[:, k, 1] = y, p
        out[:, k, 2] = ve if spool is None else spool[:, k]
        if k == L - 1:
            break
        uk = u[:, k]
        for j in range(SUBSTEPS):
            if spool is None:
                a1 = model.rates(v, p, ve, vd, uk)
                a2 = model.rates(v + 0.5 * h * a1[0], p + 0.5 * h * a1[1],
                                 ve + 0.5 * h * vd, vd + 0.5 * h * a1[2], uk)
                a3 = model.rates(v + 0.5 * h * a2[0], p + 0.5 * h * a2[1],
                                 ve + 0.5 * h * (vd + 0.5 * h * a1[2]), vd + 0.5 * h * a2[2], uk)
                a4 = model.rates(v + h * a3[0], p + h * a3[1],
                                 ve + h * (vd + 0.5 * h * a2[2]), vd + h * a3[2], uk)
                ve = ve + h / 6.0 * (vd + 2.0 * (vd + 0.5 * h * a1[2])
                                     + 2.0 * (vd + 0.5 * h * a2[2]) + vd + h * a3[2])
                vd = vd + h / 6.0 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2])
                dy = (v + 2.0 * (v + 0.5 * h * a1[0]) + 2.0 * (v + 0.5 * h * a2[0])
                      + v + h * a3[0]) / 6.0
            else:
                s0, s1 = spool[:, k], spool[:, k + 1]
                e0, em, e1 = (s0 + (s1 - s0) * (j + f) / SUBSTEPS for f in (0.0, 0.5, 1.0))
                a1 = model.rates(v, p, e0, 0.0, uk)
                a2 = model.rates(v + 0.5 * h * a1[0], p + 0.5 * h * a1[1], em, 0.0, uk)
                a3 = model.rates(v + 0.5 * h * a2[0], p + 0.5 * h * a2[1], em, 0.0, uk)
                a4 = model.rates(v + h * a3[0], p + h * a3[1], e1, 0.0, uk)
                ve = e1
                dy = (v + 2.0 * (v + 0.5 * h * a1[0]) + 2.0 * (v + 0.5 * h * a2[0])
                      + v + h * a3[0]) / 6.0
            y = y + h * dy
            v = v + h / 6.0 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0])
            p = p + h / 6.0 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1])
    return out


# -- the whole identification -------------------------------------------------------

FORCE_CUTOFF_HZ = 60.0   # zero-phase low-pass of the force balance (one filter for every term)
STILL_MARGIN = 10        # samples kept away from a stick phase (|v| < V_STILL)

# name -> unit; the order of the report and of the parameter file's comments
UNITS = {'k_q_pos': 'm^3/(s V sqrt(Pa))', 'k_q_neg': 'm^3/(s V sqrt(Pa))',
         'deadzone_pos': 'v_e', 'deadzone_neg': 'v_e', 'bias': 'v_e', 'omega_v': 'rad/s',
         'zeta_v': '', 'k_e': 'v_e/V', 'beta_e': 'Pa', 'm': 'kg', 'b': 'N s/m',
         'coulomb': 'N', 'breakaway': 'N'}


def _force_data(rec: Record, lo: int, hi: int, dt: float, prior: Dict[str, float]):
    """Return the force balance's terms through one zero-phase filter, and where it holds."""
    from scipy.ndimage import binary_erosion
    from scipy.signal import butter, filtfilt

    b, a = butter(4, min(0.9, FORCE_CUTOFF_HZ * 2.0 * dt))
    y = filtfilt(b, a, rec.y[lo:hi])
    v = np.gradient(y, dt)
    v_light = _sg(rec.y[lo:hi], dt, 1)
    g1, g2 = friction_shapes(v_light, prior['v_stribeck'], prior['v_smooth'])
    moving = binary_erosion(np.abs(v_light) > V_STILL, np.ones(2 * STILL_MARGIN + 1))
    keep = moving & rec.valid[lo:hi]
    edge = 3 * int(round(1.0 / (FORCE_CUTOFF_HZ * dt)))    # the filter's start and end
    keep[:edge], keep[-edge:] = False, False
    return {'a': np.gradient(v, dt), 'v': v, 'g1': filtfilt(b, a, g1),
            'g2': filtfilt(b, a, g2), 'p': filtfilt(b, a, rec.p_load[lo:hi]), 'keep': keep}


def fit_force_balance(segs, prior, fixed=()):
    """
    Robust least squares of A_P P_L = m y'' + b y' + F_C g1(y') + F_S g2(y').

    The names in ``fixed`` stay at their prior (their sigma is returned as 0).
    """
    names = ('m', 'b', 'coulomb', 'breakaway')
    X = np.concatenate([np.column_stack([s['a'], s['v'], s['g1'], s['g2']])[s['keep']]
                        for s in segs])
    Y = np.concatenate([prior['A_p'] * s['p'][s['keep']] for s in segs])
    scale = np.array([prior[n] for n in names])
    scale = np.where(scale > 0.0, scale, 1.0)
    free = np.array([n not in fixed for n in names])
    Xs = X * scale
    Y = Y - Xs[:, ~free].sum(axis=1)        # the fixed ones at their prior (ratio 1)

    def residual(theta):
        return Xs[:, free] @ theta - Y

    n = int(free.sum())
    f = _robust_scale(residual(np.ones(n)))
    sol = least_squares(residual, np.ones(n), bounds=(np.full(n, 0.0), np.full(n, 20.0)),
                        loss='soft_l1', f_scale=f, x_scale='jac')
    value, sigma = scale.copy(), np.zeros(4)
    value[free] = sol.x * scale[free]
    sigma[free] = _sigmas(sol, residual(sol.x)) * scale[free]
    return value, sigma, len(Y)


def _noise(x: np.ndarray) -> float:
    """
    Sensor noise estimate: the standard deviation of the third difference / sqrt(20).

    For white noise var(d^3 x) = 20 sigma^2, and the third difference removes
    a smooth signal to O(dt^3): an upper bound where the signal has content
    near the Nyquist rate.
    """
    d3 = np.diff(x, 3)
    return float(1.4826 * np.median(np.abs(d3 - np.median(d3))) / math.sqrt(20.0))


def _nrmse(sim: np.ndarray, meas: np.ndarray) -> float:
    spread = float(np.std(meas))
    return float(np.sqrt(np.mean((sim - meas) ** 2)) / spread) if spread > 0 else math.inf


class _Estimates:
    """The estimates as they are made: each kept, or its prior with the reason."""

    def __init__(self, prior: Dict[str, float], pieces, dt: float, report: List[str]):
        self.prior, self.pieces, self.dt, self.report = prior, pieces, dt, report
        self.est: Dict[str, Estimate] = {}
        self.delay = 0

    def put(self, name: str, value: float, sigma: float, source: str, why: str = '') -> None:
        """Keep an estimate, or its prior where it is not finite or not determined."""
        p = self.prior[name if name not in ('k_q_pos', 'k_q_neg') else 'k_q']
        why = why or _undetermined(name, value, sigma)
        if why:
            self.est[name] = Estimate(name, p, abs(p) if p else 1.0, p, UNITS[name], False,
                                      why, source)
        else:
            self.est[name] = Estimate(name, float(value), float(sigma), p, UNITS[name], True,
                                      '', source)

    def refit(self, names, fit, source: str) -> None:
        """Put ``fit()``'s estimates; again with the undetermined ones at their prior."""
        value, sigma = fit(())
        for name in names:
            self.put(name, value[name], sigma[name], source)
        fixed = [n for n in names if not self.est[n].identified]
        if fixed and len(fixed) < len(names):
            # what the data do not determine stays at its prior: the others again, given it
            value, sigma = fit(fixed)
            for name in names:
                if name not in fixed:
                    self.put(name, value[name], sigma[name],
                             f'{source}, ' + ', '.join(fixed) + ' at the prior')

    def spool(self) -> None:
        """Spool: output error against the recorded command."""
        names = ('omega_v', 'zeta_v', 'k_e', 'bias')
        u_all = np.concatenate([r.u[lo:hi][r.valid[lo:hi]] for r, lo, hi in self.pieces])
        if np.std(u_all) < 1e-3:
            why = f'the command hardly varies (std {np.std(u_all):.2g} V)'
            for name in names:
                self.put(name, math.nan, math.nan, 'spool output error', why)
            return

        def fit(fixed):
            if not fixed:
                value, sigma, self.delay, _ = fit_spool(self.pieces, self.prior, self.dt)
            else:
                value, sigma, _, _ = fit_spool(self.pieces, self.prior, self.dt, fixed,
                                               (self.delay,))
            return value, sigma
        self.refit(names, fit, 'spool output error')
        if self.delay:
            self.report.append(f'the spool answers the command {self.delay} sample(s) late: '
                               'the model simulates that delay')

    def flow(self) -> None:
        """Flow: equation error of the pressure equation."""
        prior = self.prior
        segs = [_filtered(r, lo, hi, self.dt, prior) for r, lo, hi in self.pieces]
        ve = np.concatenate([s['ve_raw'][s['keep']] for s in segs])
        count = {'pos': int(np.count_nonzero(ve > prior['deadzone_pos'] + 0.05)),
                 'neg': int(np.count_nonzero(ve < -prior['deadzone_neg'] - 0.05))}
        value, sigma = fit_flow(segs, prior, self.dt)
        c = value[4]
        lack = {side: n < MIN_OPEN_SAMPLES for side, n in count.items()}
        for i, name in enumerate(('k_q_pos', 'k_q_neg', 'deadzone_pos', 'deadzone_neg')):
            side = name.split('_')[-1]
            why = (f'only {count[side]} samples with the spool open in the '
                   f'{"positive" if side == "pos" else "negative"} direction '
                   f'(needs {MIN_OPEN_SAMPLES})' if lack[side] else '')
            self.put(name, value[i], sigma[i], 'flow equation error', why)
        beta = prior['V0'] / (2.0 * c)
        self.put('beta_e', beta, beta * sigma[4] / c, 'flow equation error',
                 'the spool never opened' if all(lack.values()) else '')

    def force(self) -> None:
        """Force balance: equation error of the piston's motion."""
        names = ('m', 'b', 'coulomb', 'breakaway')
        fsegs = [_force_data(r, lo, hi, self.dt, self.prior) for r, lo, hi in self.pieces]
        moving = sum(int(s['keep'].sum()) for s in fsegs)
        if moving < MIN_MOVING:
            why = (f'only {moving} samples with the piston moving (|v| > {V_STILL:g} m/s, '
                   f'needs {MIN_MOVING})')
            for name in names:
                self.put(name, math.nan, math.nan, 'force equation error', why)
            return

        def fit(fixed):
            value, sigma, _ = fit_force_balance(fsegs, self.prior, tuple(fixed))
            return dict(zip(names, value)), dict(zip(names, sigma))
        self.refit(names, fit, 'force equation error')


def _undetermined(name: str, value: float, sigma: float) -> str:
    """Return why an estimate is not kept ('' if it is)."""
    limit = MAX_RELATIVE.get(name, MAX_RELATIVE['default'])
    if not (math.isfinite(value) and math.isfinite(sigma)):
        return 'the fit did not converge to a finite value'
    if name == 'bias':
        return (f'sigma {sigma:.3g} > {BIAS_MAX_SIGMA:g} v_e: the command does not vary enough'
                if sigma > BIAS_MAX_SIGMA else '')
    if not (value > 0.0 and sigma / value <= limit) \
            and not (name.startswith('deadzone') and sigma <= 0.01):
        return (f'relative uncertainty {sigma / abs(value) if value else math.inf:.2g} > '
                f'{limit:g}: the excitation does not determine it')
    return ''


def identify(records: Sequence[Record], prior: Dict[str, float], holdout: float = 0.25,
             free_run_seconds: float = 5.0,
             progress: Optional[Callable[[str], None]] = None) -> Identification:
    """
    Identify the model from ``records`` (the first 1 - holdout of each is fitted).

    ``prior`` holds the nominal model's keys (m, A_p, V0, beta_e, k_e, omega_v,
    zeta_v, P_s, b, k_q, deadzone_pos, deadzone_neg) and the rig's coulomb,
    breakaway, v_stribeck, v_smooth and bias: A_p, V0, P_s and the Stribeck
    shape are taken as known; everything else is estimated where the data
    determine it, and keeps its prior (flagged, with the reason) where not.
    """
    say = progress or (lambda text: None)
    dts = [rec.dt for rec in records]
    dt = float(np.median(dts))
    report: List[str] = []
    if max(dts) - min(dts) > 1e-6 * dt:
        report.append(f'the bags have different sample periods ({min(dts):g} to {max(dts):g}'
                      f' s): fitted at {dt:g} s')
    split = list(_split(records, holdout))
    fit_pieces = [(r, lo, hi) for r, lo, hi, part in split if part == 'fit']
    held = [(r, lo, hi) for r, lo, hi, part in split if part == 'held_out']
    if not fit_pieces:
        raise ValueError('no gap-free piece long enough to fit')
    fit = _Estimates(prior, fit_pieces, dt, report)
    for stage in (fit.spool, fit.flow, fit.force):
        say(stage.__name__)
        stage()
    for name, e in fit.est.items():
        if not e.identified:
            report.append(f'{name} not identified: {e.why}; prior {e.prior:.4g} kept')
    noise = {name: float(np.median([_noise(getattr(r, name)[lo:hi])
                                    for r, lo, hi in fit_pieces]))
             for name in ('y', 'p_load', 'spool')}
    result = Identification(fit.est, fit.delay, noise, {}, report, list(records))
    say('quality')
    _quality(result, prior, held, dt, free_run_seconds)
    return result


def rig_model(result: Identification, prior: Dict[str, float]) -> RigModel:
    """Return the identified model as a RigModel (priors where not identified)."""
    v = result.value
    return RigModel(
        m=v('m'), A_p=prior['A_p'], C=prior['V0'] / (2.0 * v('beta_e')), P_s=prior['P_s'],
        b=v('b'), coulomb=v('coulomb'), breakaway=v('breakaway'),
        v_stribeck=prior['v_stribeck'], v_smooth=prior['v_smooth'], k_q_pos=v('k_q_pos'),
        k_q_neg=v('k_q_neg'), deadzone_pos=v('deadzone_pos'), deadzone_neg=v('deadzone_neg'),
        omega_v=v('omega_v'), zeta_v=v('zeta_v'), k_e=v('k_e'), bias=v('bias'))


def _state(rec: Record, lo: int, hi: int, dt: float) -> np.ndarray:
    """(n, 5) state estimates (y, v, P_L, v_e, v_e') of a piece from its filtered signals."""
    return np.column_stack([_sg(rec.y[lo:hi], dt), _sg(rec.y[lo:hi], dt, 1),
                            _sg(rec.p_load[lo:hi], dt), _sg(rec.spool[lo:hi], dt),
                            _sg(rec.spool[lo:hi], dt, 1)])


def _delayed(u: np.ndarray, delay: int) -> np.ndarray:
    return np.concatenate((np.full(delay, u[0]), u[:len(u) - delay])) if delay else u


def _quality(result: Identification, prior, held, dt: float, free_run_seconds: float) -> None:
    """One-step-ahead and free-run NRMSE on the held-out data; the plot's data."""
    if not held:
        result.report.append('no held-out data: fit quality not computed')
        return
    model = rig_model(result, prior)
    h = WINDOW // 2
    one = {'y': [], 'p_load': [], 'spool': []}
    meas1 = {'y': [], 'p_load': [], 'spool': []}
    free = {'y': [], 'p_load': [], 'spool': []}
    measf = {'y': [], 'p_load': [], 'spool': []}
    plot = None
    for rec, lo, hi in held:
        x = _state(rec, lo, hi, dt)
        u = _delayed(rec.u[lo:hi], result.delay)
        idx = np.arange(h, hi - lo - h - 1)
        pred = simulate(model, x[idx], np.column_stack([u[idx], u[idx + 1]]), dt)[:, 1, :]
        ok = rec.valid[lo:hi][idx + 1]
        for j, name in enumerate(('y', 'p_load', 'spool')):
            one[name].append(pred[ok, j])
            meas1[name].append(getattr(rec, name)[lo:hi][idx + 1][ok])
        n = min(hi - lo - 2 * h, int(round(free_run_seconds / dt)))
        if n < 10:
            continue
        sim = simulate(model, x[h:h + 1], u[h:h + n][None, :], dt)[0]
        ok = rec.valid[lo + h:lo + h + n]
        for j, name in enumerate(('y', 'p_load', 'spool')):
            free[name].append(sim[ok, j])
            measf[name].append(getattr(rec, name)[lo + h:lo + h + n][ok])
        if plot is None:
            plot = {'t': rec.t[lo + h:lo + h + n] - rec.t[lo + h], 'bag': str(rec.path)}
            for j, name in enumerate(('y', 'p_load', 'spool')):
                plot[name] = getattr(rec, name)[lo + h:lo + h + n]
                plot[name + '_sim'] = sim[:, j]
    result.quality = {
        # what the sensor noise alone gives: NRMSE of a perfect model
        'noise_floor': {k: result.noise[k] / float(np.std(np.concatenate(meas1[k])))
                        for k in meas1},
        'one_step': {k: _nrmse(np.concatenate(one[k]), np.concatenate(meas1[k])) for k in one},
        'free_run': ({k: _nrmse(np.concatenate(free[k]), np.concatenate(measf[k]))
                      for k in free} if free['y'] else {})}
    result.held_out = plot
