# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
FT-DOTC's default gains from the rig's own scales (docs/derivation.md 11).

A parameter the spec marks ``scaled`` whose value is ``fields.FROM_MODEL`` (-1)
takes the value ``scaled_defaults`` derives from the nominal model, the
control rate, the assumed loop latency, the command range and the sensors'
noise; any other value is an explicit, absolute gain and is kept.  The
per-unit coefficients below are the hand-searched paper-rig set divided by
that rig's scales, so on the paper rig the scaled defaults are that set.
"""

from dataclasses import dataclass, fields
import math
from typing import Any, Dict, Mapping, Tuple

from eha_control.control import spec
from eha_control.control.fields import FROM_MODEL, SCALED_DEFAULTS

# The loop's frequencies: a valve or a hydraulic mode faster than the loop can
# use counts as the fastest it can (the paper rig, 1 kHz, 3 periods of latency,
# sits exactly at both caps: omega_v = 0.608 / t_loop, omega_h = 1.348 / t_loop).
CAP_VALVE = 0.608
CAP_HYDRAULIC = 1.3484
# Pressure noise seen at the valve, as a share of the command range, that the
# chain tolerates at full speed (the paper rig's: 2 mV of a 10 V valve).
NOISE_BUDGET = 1.962e-4
# Observer bandwidths stay below half the Nyquist rate.
NYQUIST_SHARE = 0.5
# The latency predictor looks ahead at most LATENCY_MAX periods, and no further
# than the oil column and the valve together turn PREDICTION_TURN rad (paper rig:
# (337 + 152) rad/s x 3 ms = 1.47 rad): a prediction of the nominal model over
# more of them feeds the model's errors back amplified (servo_small diverged
# at 3 periods; test_bench with its mass x1.3 tracks to 9 mm at 2, 0.03 mm at 1;
# servo_small at 0 tracks k_q x1.3 to 0.57 mm, at 1 to 0.02 mm).
LATENCY_MAX = 3
PREDICTION_TURN = 1.8
# The command's rate limit, in u_max per second per rad/s of the (capped) valve
# bandwidth: a command that moves faster than the valve can usefully follow is
# a spike (noise or a friction reversal through the chain's high-gain terms),
# and one sample of a saturated spike is what threw the fast rigs' worst
# variants off by mm (test_bench mc014: one -15 V sample at a reversal, 8.7 mm).
# The identification experiment's dither is its own excitation: not limited.
RATE_SHARE = 0.2
RATE_UNLIMITED = 1000.0     # u_max/s: 0 to u_max in 1 ms, the limit before (no limit)


@dataclass(frozen=True)
class Scales:
    """The rig's own scales, from the nominal model and the loop."""

    K: float            # m/s per V: k_q k_e sqrt(P_s) / A_p, the loop gain
    omega_h: float      # rad/s: sqrt(2 beta_e A_p^2 / (V0 m)), the hydraulic mode
    omega_v: float      # rad/s: the valve
    omega_hc: float     # the two, capped by what the loop's delay t_loop allows
    omega_vc: float
    t_loop: float       # s: (latency_samples + 1) / rate_hz
    c_g_h: float        # Pa/s per v_e: 2 beta_e k_q sqrt(P_s) / V0, pressure rate per opening
    accel: float        # m/s^2: P_s A_p / m, the largest acceleration
    noise: float        # >= 1: pressure noise at the valve over NOISE_BUDGET u_max


def scales(p: Mapping[str, Any]) -> Scales:
    """Return the scales of the flat parameters ``p`` (model.*, rate, latency, sensors)."""
    m, a, v0 = float(p['model.m']), float(p['model.A_p']), float(p['model.V0'])
    beta, k_e, k_q = float(p['model.beta_e']), float(p['model.k_e']), float(p['model.k_q'])
    p_s, w_v = float(p['model.P_s']), float(p['model.omega_v'])
    periods = p['latency_samples']
    periods = latency(p) if periods == FROM_MODEL else int(periods)
    t_loop = (periods + 1) / float(p['rate_hz'])
    w_h = math.sqrt(2.0 * beta * a * a / (v0 * m))
    w_vc = min(w_v, CAP_VALVE / t_loop)
    c_g_h = 2.0 * beta * k_q * math.sqrt(p_s) / v0
    # pressure noise differentiated at the valve's speed, as the opening it asks for
    u_noise = float(p['sensors.sigma_p_load']) * w_vc / (c_g_h * k_e)
    return Scales(K=k_q * k_e * math.sqrt(p_s) / a, omega_h=w_h, omega_v=w_v,
                  omega_hc=min(w_h, CAP_HYDRAULIC / t_loop), omega_vc=w_vc, t_loop=t_loop,
                  c_g_h=c_g_h, accel=p_s * a / m,
                  noise=max(1.0, u_noise / (NOISE_BUDGET * float(p['u_max']))))


def latency(p: Mapping[str, Any]) -> int:
    """Return the latency the predictor assumes by default: LATENCY_MAX or fewer periods."""
    m, a, v0 = float(p['model.m']), float(p['model.A_p']), float(p['model.V0'])
    w_h = math.sqrt(2.0 * float(p['model.beta_e']) * a * a / (v0 * m))
    turn = w_h + float(p['model.omega_v'])
    return min(LATENCY_MAX, int(PREDICTION_TURN * float(p['rate_hz']) / turn))


# The paper rig's scales: the per-unit coefficients are its hand-searched set
# (config/tuned/paper.yaml) divided by these, so it keeps that set exactly.
PAPER_OMEGA_H = math.sqrt(2.0 * 1.0e9 * 0.01 ** 2 / (0.004 * 440.0))   # 337.1 rad/s
PAPER_OMEGA_V = 152.0
PAPER_RATE = 1000.0
PAPER_ACCEL = 1.0e7 * 0.01 / 440.0                                      # P_s A_p / m
PAPER_C_G_H = 2.0 * 1.0e9 * 1.0e-6 * math.sqrt(1.0e7) / 0.004
PAPER_MASS_AREA = 440.0 / 0.01                                          # m / A_p
PAPER_SIGMA = (1.0e-5, 1.0e4, 1.0e-3)                                   # y, P_L, v_e
# FTDO (16) per channel: the frequency it runs at ('h' hydraulic, 'v' valve),
# the paper's beta and lambda, and the channel's error scale: its noise, a
# velocity and a spool rate at that frequency
_FTDO = ((2, 'h', 18.1, 300.0), (3, 'h', 1.0e4, 3.0e6), (5, 'v', 50.0, 100.0))


def _error_scale(i: int, sigma: Tuple[float, float, float], w: float) -> float:
    return {2: sigma[0] * w, 3: sigma[1], 5: sigma[2] * w}[i]


def scaled_defaults(p: Mapping[str, Any]) -> Dict[str, float]:
    """Return the model-derived value of every scaled parameter (docs/derivation.md 11)."""
    s = scales(p)
    wh, wv, nu = s.omega_hc, s.omega_vc, s.noise
    rh, rv = wh / PAPER_OMEGA_H, wv / PAPER_OMEGA_V     # frequency ratios to the paper's
    rate = float(p['rate_hz'])
    guard = NYQUIST_SHARE * math.pi * rate
    sigma = (float(p['sensors.sigma_y']), float(p['sensors.sigma_p_load']),
             float(p['sensors.sigma_spool']))
    ry, rp, rs = (x / x0 for x, x0 in zip(sigma, PAPER_SIGMA))
    # outer loop: the slower of valve and hydraulic mode; a1 tau = 1.05 keeps rule
    # (36) a1 > 1/tau.  Every default depends on the model, the loop and the sensors
    # only, never on another gain: a live gain change leaves the others as they are.
    a1 = 21.0 * min(rv, rh)
    tau = 1.05 / a1
    # the FTDO's filter: above the hydraulic mode, and never slower than a share of
    # the rate (its delay 3 / omega_f counts against the loop's on a slow rig too:
    # press_heavy tracks 4x better at 300 rad/s than at 579 rh = 184)
    f_omega = min(579.0 * max(rh, rate / PAPER_RATE) * nu ** -0.3, guard)
    out = {
        'gains.tau': tau, 'gains.delta_t': 3.0 * tau, 'gains.a1': a1,
        # velocity stage: at the hydraulic mode, slowed by the noise it feeds the valve,
        # and a2 dt <= 0.4 as on the paper rig (servo_small: a2 = 800 at 1 kHz diverged
        # with its mass x1.3, 400 tracks to 0.05 mm)
        'gains.a2': max(min(400.0 * rh, 0.4 * rate) / nu, 2.0 * a1),
        'gains.a3': 29.7 * rv, 'gains.a4': 23.0 * rv * nu ** -0.25,
        'gains.a5': 425.0 * rv * nu ** -0.5,
        # robust gains in units of what they bound; boundary layers above the noise
        'gains.theta2': 0.1 * s.accel / PAPER_ACCEL, 'gains.theta3': 1.0e6 * rp * rv,
        'gains.theta5': 8.28 * rs * rv * rv,
        'gains.phi2': 0.05 * ry * rh, 'gains.phi3': 1.0e5 * rp, 'gains.phi5': 1.0 * rs * rv,
        # Lyapunov weights: the skew pairs they leave at fixed shares of omega_v
        'gains.c23': 1.0 * (rv * float(p['model.m']) / float(p['model.A_p'])
                            / PAPER_MASS_AREA) ** 2,
        'gains.c34': 1.0e-16 * (rv * PAPER_C_G_H / s.c_g_h) ** 2,
        'gains.c45': 46.9 * rv * rv,
        'gains.dz_width': 0.0094 * rs, 'gains.dz_filter_omega': min(300.0 * rv, guard),
        'observer.filter_omega': f_omega,
        'observer.omega_pos': min(210.0 * rh, guard),
        'observer.omega_spool': min(883.0 * rv * nu ** -0.33, guard),
        'observer.kq_adapt_rate': 3.84 * a1 / 21.0,
        'limits.command_rate': (RATE_UNLIMITED if p.get('controller') == 'identification'
                                else min(RATE_SHARE * wv, RATE_UNLIMITED)),
    }
    # FTDO (16): beta sig(e)^gamma and lambda sqrt(r) carry the channel's units:
    # beta ~ w e^(1 - gamma), lambda ~ sqrt(e) w^1.5 for the error scale e at w
    gamma = int(p['observer.q']) / int(p['observer.p'])
    for i, mode, beta, lam in _FTDO:
        w, w0 = (wh, PAPER_OMEGA_H) if mode == 'h' else (wv, PAPER_OMEGA_V)
        e_ratio = _error_scale(i, sigma, w) / _error_scale(i, PAPER_SIGMA, w0)
        out[f'observer.beta{i}'] = beta * (w / w0) * e_ratio ** (1.0 - gamma)
        out[f'observer.lambda{i}'] = lam * math.sqrt(e_ratio) * (w / w0) ** 1.5
        out[f'observer.kappa{i}'] = 300.0 * rate / PAPER_RATE
    return out


SCALED_DEFAULTS[:] = [scaled_defaults]     # the MODEL_FACTOR bounds' values (fields.py)


def _scaled_names() -> Tuple[str, ...]:
    names = []
    for group in fields(spec.Params):
        cls: Any = group.type
        names += [spec.prefix(cls) + f.name for f in fields(cls) if f.metadata.get('scaled')]
    return tuple(names)


SCALED = _scaled_names()


def from_model(p: Mapping[str, Any]) -> Tuple[str, ...]:
    """Return the scaled parameters of ``p`` that ask for their model-derived value."""
    return tuple(n for n in SCALED if p.get(n) == FROM_MODEL)


def resolve(p: Mapping[str, Any]) -> Dict[str, Any]:
    """Return ``p`` with every FROM_MODEL value replaced by its scaled default."""
    asked = from_model(p)
    if not asked:
        return dict(p)
    out = dict(p)
    if 'latency_samples' in asked:      # the scales below depend on it
        out['latency_samples'] = latency(p)
    derived = scaled_defaults(out)
    out.update({n: derived[n] for n in asked if n in derived})
    return out


def describe(p: Mapping[str, Any]) -> str:
    """Say which gain set ``p`` runs: scaled from the model, explicit, or both."""
    asked = from_model(p)
    explicit = [n for n in SCALED if n not in asked]
    s = scales(p)
    rig = (f'K = {s.K:.4g} m/s/V, omega_h = {s.omega_h:.4g} rad/s, omega_v = '
           f'{s.omega_v:.4g} rad/s, noise factor {s.noise:.3g}')
    if not explicit:
        return f'gains: scaled defaults from the model ({rig})'
    if not asked:
        return f'gains: explicit (absolute) set, all {len(explicit)} given'
    return (f'gains: scaled defaults from the model ({rig}) except {len(explicit)} '
            f'explicit: {", ".join(explicit)}')
