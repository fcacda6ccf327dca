# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# The robustness box of `eha robustness` (docs/robustness.md), defined once.
#
# Only the TRUE rig changes: every multiplier is applied as the scenario
# override rig.model_error.<key> = <value>, latency as delay_samples; the
# controller keeps the nominal model of its scenario (its model.* parameters
# are pinned to the unperturbed values).  Nominal = every multiplier 1,
# latency 0, i.e. the base scenario itself (noise on: noise x1 is its level).
axes:
  m:        {keys: [m], range: [0.7, 1.3]}         # moving mass
  beta_e:   {keys: [beta_e], range: [0.7, 1.3]}    # effective bulk modulus
  k_q:      {keys: [k_q], range: [0.7, 1.3]}       # valve flow gain
  omega_v:  {keys: [omega_v], range: [0.7, 1.3]}   # valve bandwidth
  b:        {keys: [b], range: [0.5, 3.0]}         # viscous friction
  friction: {keys: [coulomb, breakaway], range: [0.5, 2.0]}   # Coulomb and breakaway together
  deadzone: {keys: [deadzone], range: [0.5, 1.5]}  # valve dead-zone width (controller keeps its overlap)
  bias:     {keys: [bias], range: [0.0, 2.0]}      # spool bias
  noise:    {keys: [noise], range: [1.0, 3.0]}     # sensor noise standard deviation
  latency:  {delay_samples: [0, 4]}                # commands reach the valve 0..4 periods late
monte_carlo:
  samples: 200      # combined variants, each axis uniform in its range (latency uniform integer)
  seed: 0           # numpy default_rng(seed)
  duration: 10.0    # s, every run of the box (corners too)
rigs:
  paper:
    scenario: paper_noise
    target_rms_e1_after_1s: 1.0e-3     # m (issue 8)
    v_max: 1.0                          # m/s the valve delivers: every reference stays below
    # every reference has y_d(0) = 0 and y_d'(0) = 0 except the scenario's sine
    # (y_d'(0) = 1 m/s, as in the paper); peak velocities stay within the
    # ~1 m/s the 600 L/min valve delivers (docs/robustness.md)
    references:
      sine: {}                          # the scenario's: 1.0 sin t m, peak 1 m/s
      multisine:                        # 0.6 m total, peak 0.85 m/s over 10 s
        type: multisine
        amplitudes: [0.3, 0.18, 0.12]
        omegas: [0.7, 1.9, 4.3]
        phases: [0.44, -3.08, -1.27]    # y_d(0) ~ 0, y_d'(0) ~ 0
        offset: 0.0
      trapezoid:                        # rest, move, rest: +-0.25 m, peak 0.90 m/s
        type: steps
        levels: [0.0, 0.25, 0.25, -0.25, -0.25, 0.0]
        period: 2.0
        transition: 1.5
      stick_slip:                       # 5 mm at 0.2 Hz, peak 6.3 mm/s
        type: sine
        amplitude: 0.005
        omega: 1.2566
        phase: 0.0
        offset: 0.0
  realistic:
    scenario: realistic_tracking
    target_rms_e1_after_1s: 0.5e-3     # m (issue 8)
    v_max: 0.1                          # m/s
    # the 90 L/min valve delivers about 0.1 m/s
    references:
      sine: {}                          # the scenario's: 0.05 sin t m, peak 0.05 m/s
      multisine:                        # 0.05 m total, peak 0.07 m/s
        type: multisine
        amplitudes: [0.025, 0.015, 0.01]
        omegas: [0.7, 1.9, 4.3]
        phases: [0.44, -3.08, -1.27]
        offset: 0.0
      trapezoid:                        # +-0.02 m, peak 0.072 m/s
        type: steps
        levels: [0.0, 0.02, 0.02, -0.02, -0.02, 0.0]
        period: 2.0
        transition: 1.5
      stick_slip:
        type: sine
        amplitude: 0.005
        omega: 1.2566
        phase: 0.0
        offset: 0.0
