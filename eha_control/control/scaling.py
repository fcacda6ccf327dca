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
FT-DOTC's default gains from the rig's own scales (docs/derivation.md 11).

A parameter the spec marks ``scaled`` whose value is ``spec.FROM_MODEL`` (0)
takes the value ``scaled_defaults`` derives from the nominal model, the
control rate, the assumed loop latency, the command range and the sensors'
noise; any other value is an explicit, absolute gain and is kept.  The
per-unit coefficients below are the hand-searched paper-rig set divided by
that rig's scales, so on the paper rig the scaled defaults are that set.
"""

from dataclasses import dataclass, fields
import math
from typing import Dict, Mapping, Tuple

from eha_control.control import spec

# The loop's frequencies: a valve or a hydraulic mode faster than the loop can
# use counts as the fastest it can (the paper rig, 1 kHz, 3 periods of latency,
# sits exactly at both caps: omega_v = 0.608 / t_loop, omega_h = 1.348 / t_loop).
CAP_VALVE = 0.608
CAP_HYDRAULIC = 1.348
# Pressure noise seen at the valve, as a share of the command range, that the
# chain tolerates at full speed (the paper rig's: 2 mV of a 10 V valve).
NOISE_BUDGET = 1.962e-4
# Observer bandwidths stay below half the Nyquist rate.
NYQUIST_SHARE = 0.5
# The latency predictor looks ahead at most LATENCY_MAX periods, and no further
# than the rig's fastest mode turns PREDICTION_TURN rad (paper rig: 337 rad/s,
# 3 ms, 1.01 rad): a prediction over more of a fast, lightly damped mode feeds
# the observer's errors back amplified (servo_small diverges at 3 periods).
LATENCY_MAX = 3
PREDICTION_TURN = 1.05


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


def scales(p: Mapping[str, object]) -> Scales:
    """Return the scales of the flat parameters ``p`` (model.*, rate, latency, sensors)."""
    m, a, v0 = float(p['model.m']), float(p['model.A_p']), float(p['model.V0'])
    beta, k_e, k_q = float(p['model.beta_e']), float(p['model.k_e']), float(p['model.k_q'])
    p_s, w_v = float(p['model.P_s']), float(p['model.omega_v'])
    t_loop = (int(p['latency_samples']) + 1) / float(p['rate_hz'])
    w_h = math.sqrt(2.0 * beta * a * a / (v0 * m))
    w_vc = min(w_v, CAP_VALVE / t_loop)
    c_g_h = 2.0 * beta * k_q * math.sqrt(p_s) / v0
    # pressure noise differentiated at the valve's speed, as the opening it asks for
    u_noise = float(p['sensors.sigma_p_load']) * w_vc / (c_g_h * k_e)
    return Scales(K=k_q * k_e * math.sqrt(p_s) / a, omega_h=w_h, omega_v=w_v,
                  omega_hc=min(w_h, CAP_HYDRAULIC / t_loop), omega_vc=w_vc, t_loop=t_loop,
                  c_g_h=c_g_h, accel=p_s * a / m,
                  noise=max(1.0, u_noise / (NOISE_BUDGET * float(p['u_max']))))


def latency(p: Mapping[str, object]) -> int:
    """Return the latency the predictor assumes by default: LATENCY_MAX or fewer periods."""
    m, a, v0 = float(p['model.m']), float(p['model.A_p']), float(p['model.V0'])
    w_h = math.sqrt(2.0 * float(p['model.beta_e']) * a * a / (v0 * m))
    fastest = max(w_h, float(p['model.omega_v']))
    return min(LATENCY_MAX, int(PREDICTION_TURN * float(p['rate_hz']) / fastest))


def scaled_defaults(p: Mapping[str, object]) -> Dict[str, float]:
    """Return the model-derived value of every scaled parameter (docs/derivation.md 11)."""
    s = scales(p)
    wh, wv, nu = s.omega_hc, s.omega_vc, s.noise
    guard = NYQUIST_SHARE * math.pi * float(p['rate_hz'])
    sy, sp, ss = (float(p['sensors.sigma_y']), float(p['sensors.sigma_p_load']),
                  float(p['sensors.sigma_spool']))
    # outer loop: the slower of valve and hydraulic mode; a1 tau = 1.05 keeps (36)
    a1 = min(0.1382 * wv, 0.06230 * wh)
    tau = 1.05 / a1
    # the FTDO's filter: above the hydraulic mode, and never slower than a share of
    # the rate (its delay 3 / omega_f counts against the loop's on a slow rig too:
    # press_heavy tracks 4x better at 300 rad/s than at 1.718 omega_h = 95)
    f_omega = min(max(1.718 * wh, 0.579 * float(p['rate_hz'])) * nu ** -0.3, guard)
    out = {
        'gains.tau': tau, 'gains.delta_t': 3.0 * tau, 'gains.a1': a1,
        # velocity stage: at the hydraulic mode, slowed by the noise it feeds the valve
        'gains.a2': max(1.187 * wh / nu, 2.0 * a1),
        'gains.a3': 0.1954 * wv, 'gains.a4': 0.1513 * wv * nu ** -0.25,
        'gains.a5': 2.796 * wv * nu ** -0.5,
        # robust gains in units of what they bound; boundary layers above the noise
        'gains.theta2': 4.4e-4 * s.accel, 'gains.theta3': 0.6579 * sp * wv,
        'gains.theta5': 0.3584 * ss * wv * wv,
        'gains.phi2': 14.83 * sy * wh, 'gains.phi3': 10.0 * sp, 'gains.phi5': 6.579 * ss * wv,
        # Lyapunov weights: the skew pairs they leave at fixed shares of omega_v
        'gains.c23': (1.495e-7 * wv * float(p['model.m']) / float(p['model.A_p'])) ** 2,
        'gains.c34': (0.1040 * wv / s.c_g_h) ** 2, 'gains.c45': 2.030e-3 * wv * wv,
        'gains.dz_width': 9.4 * ss, 'gains.dz_filter_omega': min(1.974 * wv, guard),
        'observer.filter_omega': f_omega,
        'observer.omega_pos': min(0.6230 * wh, guard),
        'observer.omega_spool': min(5.809 * wv * nu ** -0.33, guard),
        'observer.kq_adapt_rate': 0.1829 * a1,
    }
    # FTDO (16): beta sig(e)^gamma and lambda sqrt(r) carry the channel's units;
    # each channel's error scale is its noise (velocity and spool rate at their mode)
    gamma = int(p['observer.q']) / int(p['observer.p'])
    for i, w, err, beta, lam in ((2, wh, sy * wh, 0.5234, 0.8348), (3, wh, sp, 0.7451, 4.847),
                                 (5, wv, ss * wv, 0.6989, 0.1369)):
        out[f'observer.beta{i}'] = beta * w * err ** (1.0 - gamma)
        out[f'observer.lambda{i}'] = lam * math.sqrt(err) * w ** 1.5
        out[f'observer.kappa{i}'] = 0.3 * float(p['rate_hz'])
    return out


def _scaled_names() -> Tuple[str, ...]:
    names = []
    for group in fields(spec.Params):
        cls = group.type
        names += [cls.PREFIX + f.name for f in fields(cls) if f.metadata.get('scaled')]
    return tuple(names)


SCALED = _scaled_names()


def from_model(p: Mapping[str, object]) -> Tuple[str, ...]:
    """Return the scaled parameters of ``p`` that ask for their model-derived value."""
    asked = tuple(n for n in SCALED if p.get(n) == spec.FROM_MODEL)
    return asked + (('latency_samples',) if p.get('latency_samples') ==
                    spec.LATENCY_FROM_MODEL else ())


def resolve(p: Mapping[str, object]) -> Dict[str, object]:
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


def describe(p: Mapping[str, object]) -> str:
    """Say which gain set ``p`` runs: scaled from the model, explicit, or both."""
    asked = from_model(p)
    explicit = [n for n in SCALED + ('latency_samples',) if n not in asked]
    s = scales(resolve(p))
    rig = (f'K = {s.K:.4g} m/s/V, omega_h = {s.omega_h:.4g} rad/s, omega_v = '
           f'{s.omega_v:.4g} rad/s, noise factor {s.noise:.3g}')
    if not explicit:
        return f'gains: scaled defaults from the model ({rig})'
    if not asked:
        return f'gains: explicit (absolute) set, all {len(explicit)} given'
    return (f'gains: scaled defaults from the model ({rig}) except {len(explicit)} '
            f'explicit: {", ".join(explicit)}')
