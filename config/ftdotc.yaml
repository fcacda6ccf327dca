# Copyright 2026 The eha_control authors
# SPDX-License-Identifier: Apache-2.0
#
# Parameters of ftdotc_node:
#   ros2 run eha_control ftdotc_node --ros-args --params-file config/ftdotc.yaml
# The offline simulator reads the same file.  Generated from
# eha_control/control/spec.py by tools/write_ftdotc_yaml.py; docs/parameters.md
# lists every rule, docs/derivation.md explains every gain.  "/**/ftdotc_node"
# applies in any namespace (the node runs in /eha unless -r __ns:=/rig3 moves it).
/**/ftdotc_node:
  ros__parameters:
    controller: ftdotc  # the controller that runs (control/spec.py REGISTRY)
    mode: output_feedback  # output_feedback: y, P_L, v_e measured; full_state: the simulator's true states (the paper's proofs)
    robust_form: compensation  # rho_i = Delta_hat + Theta tanh (compensation) or (Delta_hat + Theta) tanh (literal, as printed; derivation G9)
    rate_hz: 1000.0  # [Hz] control rate: the nominal period of every discretisation and of the predictor
    u_max: 10.0  # [V] valve command range: u is clipped to +-u_max
    latency_samples: -1  # [periods] loop latency assumed: observers integrate the command the valve holds, the law acts on the state predicted that far (derivation 10.1; the model's: 3, fewer on a rig too fast to predict that far, derivation 11); -1: from the model (control/scaling.py, docs/derivation.md 11)
    autostart: true  # configure and activate on start (start)
    loop: realtime  # realtime: step on a new set or at a deadline; lockstep: one step per set (a simulated rig)
    diagnostics_rate: 10.0  # [Hz] rate of /diagnostics (start)
    gains:  # Transformation (4)/(34) and the backstepping chain (8)-(14), (22)-(24); rules (36).
      tau: -1.0  # [s] time constant of mu(t) (4): the constant printed as "t" in (4), (34), (36); -1: from the model (control/scaling.py, docs/derivation.md 11)
      delta_t: -1.0  # [s] mu(t) is held at mu(delta_t) after delta_t (34); -1: from the model (control/scaling.py, docs/derivation.md 11)
      a1: -1.0  # [1/s] position stage: Phi_1 = -a1 E1; -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      a2: -1.0  # [1/s] velocity stage (8); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      a3: -1.0  # [1/s] pressure stage (10)/(24); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      a4: -1.0  # [1/s] spool position stage (12); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      a5: -1.0  # [1/s] spool rate stage (14)/(22); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      theta2: -1.0  # [m/s^2] robust gain Theta_bar_2 of the velocity stage (22); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      theta3: -1.0  # [Pa/s] robust gain Theta_bar_3 of the pressure stage (24); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      theta5: -1.0  # [1/s^2] robust gain Theta_bar_5 of the spool stage (22); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      phi2: -1.0  # [m/s] boundary layer of tanh(E2~/phi2), the smooth sgn (G8); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      phi3: -1.0  # [Pa] boundary layer of tanh(x3~/phi3); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      phi5: -1.0  # [1/s] boundary layer of tanh(x5~/phi5); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      c23: -1.0  # Lyapunov weight of the pressure stage (derivation G7); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      c34: -1.0  # Lyapunov weight of the spool position stage (G7); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      c45: -1.0  # Lyapunov weight of the spool rate stage (G7); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      antiwindup: 0.0  # [1/s] rate of the anti-windup state zeta (0 = off; derivation 5a) (live)
      dz_width: -1.0  # [v_e] smoothing width of the dead-zone inverse (derivation 6); -1: from the model (control/scaling.py, docs/derivation.md 11) (live)
      dz_filter_omega: -1.0  # [rad/s] bandwidth of the command filter of the dead-zone offset; -1: from the model (control/scaling.py, docs/derivation.md 11)
      kv_cancel: 0.0  # share of the hydraulic coupling k_v s2 the law cancels (1 = the paper's chain; derivation 10.2) (live)
    bounds:  # Lemma 1: known bounds k_i > |Delta_i| and their smooth signs (controller lemma1).
      k2: 2.0  # [m/s^2] bound k_2 > |Delta_2| (friction, eta_y) (live)
      k3: 2000000.0  # [Pa/s] bound k_3 > |Delta_3| with the nominal dead zone compensated (live)
      k5: 1500.0  # [1/s^2] bound k_5 > |Delta_5| (spool bias, eta_ve) (live)
      phi2: 0.05  # [m/s] boundary layer of k_2 tanh(E2~/phi2) (live)
      phi3: 100000.0  # [Pa] boundary layer of k_3 tanh(x3~/phi3) (live)
      phi5: 20.0  # [1/s] boundary layer of k_5 tanh(x5~/phi5) (live)
      omega_pos: 800.0  # [rad/s] velocity observer poles without Delta_hat (biased by 2 |Delta_2| / omega_pos, so faster)
    observer:  # FTDO (16)-(17), its output-feedback front end and velocity observer (derivation 4).
      p: 5  # denominator of the exponent q/p of sig(e)^(q/p) (16)
      q: 3  # numerator of the exponent q/p (16)
      beta2: -1.0  # beta_2 of (16), velocity channel; -1: from the model (control/scaling.py, docs/derivation.md 11)
      beta3: -1.0  # beta_3 of (16), pressure channel; -1: from the model (control/scaling.py, docs/derivation.md 11)
      beta5: -1.0  # beta_5 of (16), spool channel; -1: from the model (control/scaling.py, docs/derivation.md 11)
      lambda2: -1.0  # sqrt gain lambda_2 of alpha_2(r) = lambda r^1/2 + kappa r (G12); -1: from the model (control/scaling.py, docs/derivation.md 11)
      lambda3: -1.0  # sqrt gain lambda_3 of alpha_3(r) = lambda r^1/2 + kappa r (G12); -1: from the model (control/scaling.py, docs/derivation.md 11)
      lambda5: -1.0  # sqrt gain lambda_5 of alpha_5(r) = lambda r^1/2 + kappa r (G12); -1: from the model (control/scaling.py, docs/derivation.md 11)
      kappa2: -1.0  # [1/s] linear gain kappa_2 of alpha_2(r); -1: from the model (control/scaling.py, docs/derivation.md 11)
      kappa3: -1.0  # [1/s] linear gain kappa_3 of alpha_3(r); -1: from the model (control/scaling.py, docs/derivation.md 11)
      kappa5: -1.0  # [1/s] linear gain kappa_5 of alpha_5(r); -1: from the model (control/scaling.py, docs/derivation.md 11)
      filter_omega: -1.0  # [rad/s] bandwidth of the state-variable filter w^3/(s + w)^3 of output feedback (FTDO delay about 3/w); -1: from the model (control/scaling.py, docs/derivation.md 11)
      omega_pos: -1.0  # [rad/s] double pole of the position injection of the velocity observer (G11); -1: from the model (control/scaling.py, docs/derivation.md 11)
      omega_spool: -1.0  # [rad/s] double pole of the spool injection of the spool-rate observer (G11); -1: from the model (control/scaling.py, docs/derivation.md 11)
      kq_adapt_rate: -1.0  # [1/s] rate of the online estimate of k_q(true) / k_q(nominal) (0 = off; derivation 10.3); -1: from the model (control/scaling.py, docs/derivation.md 11)
    ofcdr:  # ofcdr (reconstruction of [35]): Levant observers, bounds on |dDelta_i/dt|.
      L_pos: 1000.0  # [m/s^3] bound on |dDelta_2/dt|, position channel
      L_pressure: 10000000000.0  # [Pa/s^2] bound on |dDelta_3/dt|, pressure channel
      L_spool: 10000.0  # [1/s^3] bound on |dDelta_5/dt|, spool channel
    eso:  # eso: linear extended state observers, all poles at -omega.
      omega_pos: 150.0  # [rad/s] poles of the observer of y, velocity, Delta_2
      omega_pressure: 500.0  # [rad/s] poles of the observer of P_L, Delta_3
      omega_spool: 600.0  # [rad/s] poles of the observer of v_e, its rate, Delta_5
    pid:  # pid: gains per unit of K = k_q k_e sqrt(P_s) / A_P (m/s per V): one set, both rigs.
      kp: 25.0  # [1/s] proportional gain (live)
      ki: 100.0  # [1/s^2] integral gain (live)
      kd: 0.0  # derivative gain (on the filtered measurement) (live)
      tf: 0.005  # [s] time constant of the derivative filter
      kff: 1.0  # velocity feed-forward gain (live)
      kaw: 1.0  # back-calculation anti-windup gain (live)
    identification:  # identification: the experiment of eha identify (docs/identification.md).
      y_min: -0.2  # [m] stroke window, low end: below it only the loop acts, pushing back
      y_max: 0.2  # [m] stroke window, high end
      u_limit: 9.5  # [V] the experiment never commands |u| above this (nor above u_max)
      kp: 4.0  # [1/s] proportional gain of the low-gain position loop (per unit of K, as pid.kp)
      ki: 2.0  # [1/s^2] its integral gain
      dither_amplitude: 2.0  # [V] peak of the multi-sine command dither
      dither_omega_min: 2.0  # [rad/s] lowest dither frequency
      dither_omega_max: 500.0  # [rad/s] highest dither frequency
      dither_sines: 30  # number of sines of the dither (log-spaced)
      seed: 0  # seed of the dither phases
      levels: [1.6, -1.6, 2.4, -2.4, 3.6, -3.6, 5.0, -5.0, 7.0, -7.0, 9.0, -9.0]  # [V] constant openings, one per segment period (|level| <= u_limit)
      period: 3.0  # [s] time from one constant-opening segment to the next
      hold: 0.8  # [s] duration of a constant-opening segment (ends early at the window)
      cycles: 1  # passes through levels; after the last the experiment ends by itself: it holds the piston where it is with the loop alone (no dither, no opening) and reports phase 3, done (0: repeat forever)
    reference:  # The reference y_d(t), C^5 (control/reference.py): a trajectory or run-time setpoints.
      source: trajectory  # trajectory: the function of time reference.type; topic: setpoints on ~/reference through the pre-filter
      type: hold  # hold (the position measured at activation), sine, multisine, steps (C^5 transitions) or zero
      start: blend  # blend: from the measured position at rest onto the trajectory (C^5); immediate: the trajectory at once (the paper's start at 1 m/s)
      blend_time: 1.0  # [s] shortest duration of the start blend (longer when the max_* limits need it)
      max_velocity: 0.1  # [m/s] setpoint moves: |y_d'| limit; start blend: what it may add to the trajectory's velocity
      max_acceleration: 1.0  # [m/s^2] the same for |y_d''|
      max_jerk: 10.0  # [m/s^3] the same for |y_d'''|
      amplitude: 1.0  # [m] sine: amplitude
      omega: 1.0  # [rad/s] sine: angular frequency
      phase: 0.0  # [rad] sine: phase
      offset: 0.0  # [m] sine, multisine, zero: constant added
      amplitudes: [0.5, 0.25]  # [m] multisine: amplitudes
      omegas: [1.0, 3.0]  # [rad/s] multisine: angular frequencies
      phases: [0.0, 0.0]  # [rad] multisine: phases
      levels: [0.0, 0.05, -0.05, 0.0]  # [m] steps: the levels, one per period
      period: 2.0  # [s] steps: time from one level to the next
      transition: 0.5  # [s] steps: duration of each C^5 transition
    model:  # The nominal model (2) the observer and the law use, SI units.
      m: 440.0  # [kg] moving mass
      A_p: 0.01  # [m^2] piston area
      V0: 0.004  # [m^3] chamber volume at centre
      beta_e: 1000000000.0  # [Pa] effective bulk modulus (the paper's rho)
      k_e: 0.49  # valve input gain (v_e per V)
      omega_v: 152.0  # [rad/s] valve natural frequency
      zeta_v: 0.92  # valve damping ratio
      P_s: 10000000.0  # [Pa] supply pressure
      b: 2000.0  # [N s/m] viscous friction
      k_q: 1.0e-06  # [m^3/(s V sqrt(Pa))] valve flow gain
      deadzone_pos: 0.3  # [v_e] nominal valve overlap, opening side (0: the paper's linear valve)
      deadzone_neg: 0.3  # [v_e] nominal valve overlap, closing side
    sensors:  # The sensors' noise (1 sigma, their data sheets): what the scaled defaults allow for.
      sigma_y: 1.0e-05  # [m] position noise
      sigma_p_load: 10000.0  # [Pa] load-pressure noise
      sigma_spool: 0.001  # [v_e] spool-position noise
    watchdog:  # When ftdotc_node stops controlling (0 V) and when it comes back (topic-contract.md).
      stale_timeout: 0.05  # [s] a measurement set older than this is stale: 0 V
      reset_after: 0.1  # [s] on recovery, a gap since the last stepped set up to this resumes the observer over it, a longer one restarts it
      max_stamp_jump: 10.0  # [periods] how far a set's stamp may run ahead (of the clock in realtime, of the previous set in lockstep)
      latch_faults: 5  # fault entries within latch_window that latch 0 V until deactivate + activate (0: never)
      latch_window: 10.0  # [s] the window of latch_faults
    limits:  # Plausible measurements (outside: a fault, 0 V), the soft stroke window, the command.
      position_min: -2.0  # [m] lowest plausible piston position
      position_max: 2.0  # [m] highest plausible piston position
      stroke_margin: 0.01  # [m] soft stroke window: setpoints are clamped, and a trajectory must stay, this far inside [position_min, position_max]
      pressure_trip: 1.2  # |P_L| above pressure_trip * model.P_s trips (a fault: 0 V)
      command_rate: -1.0  # [u_max/s] |du/dt| limit, in u_max per second (1000: 0 to u_max in 1 ms); the controller is told the command it limits to; a fault's 0 V is not limited; -1: from the model (control/scaling.py, docs/derivation.md 11)
      spool_margin: 2.0  # |v_e| above spool_margin * model.k_e * u_max (the valve's full opening) is implausible
    realtime:  # How the loop thread runs (ros2_control's defaults; docs/benchmarks.md measures each).
      policy: fifo  # scheduling of the loop thread: fifo, rr or other (normal) (start)
      priority: 50  # its realtime priority (ros2_control: 50) (start)
      cpus: ''  # CPUs the loop thread may run on, comma-separated ("": any) (start)
      lock_memory: true  # mlockall: no page faults in the loop (start)
      gc: freeze  # freeze: no collector pauses inside a period (young garbage is collected after the command went out); default: Python's own (start)
    io.piston:  # Where the piston position y comes from (SI value = scale * raw + offset).
      topic: piston  # topic it arrives on (relative: in the node's namespace) (start)
      type: JointState  # its message type: JointState, FluidPressure, DynamicJointState (DynamicJointState needs control_msgs: lab machines) (start)
      joint: piston  # joint name in a (Dynamic)JointState ("": the only one) (start)
      interface: position  # position, velocity or effort of a JointState; the interface name of a DynamicJointState (start)
      scale: 1.0  # [m/raw] SI per raw unit (start)
      offset: 0.0  # [m] added after scaling (start)
    io.p_load:  # Where the load pressure P_L comes from (SI value = scale * raw + offset).
      topic: load_pressure  # topic it arrives on (relative: in the node's namespace) (start)
      type: FluidPressure  # its message type: JointState, FluidPressure, DynamicJointState (DynamicJointState needs control_msgs: lab machines) (start)
      joint: ''  # joint name in a (Dynamic)JointState ("": the only one) (start)
      interface: fluid_pressure  # position, velocity or effort of a JointState; the interface name of a DynamicJointState (start)
      scale: 1.0  # [Pa/raw] SI per raw unit (start)
      offset: 0.0  # [Pa] added after scaling (start)
    io.spool:  # Where the spool position v_e comes from (SI value = scale * raw + offset).
      topic: spool  # topic it arrives on (relative: in the node's namespace) (start)
      type: JointState  # its message type: JointState, FluidPressure, DynamicJointState (DynamicJointState needs control_msgs: lab machines) (start)
      joint: spool  # joint name in a (Dynamic)JointState ("": the only one) (start)
      interface: position  # position, velocity or effort of a JointState; the interface name of a DynamicJointState (start)
      scale: 1.0  # [v_e/raw] SI per raw unit (start)
      offset: 0.0  # [v_e] added after scaling (start)
    io.p_a:  # Where the chamber pressure P_A (io.chambers.combine) comes from (SI value = scale * raw + offset).
      topic: joint_states  # topic it arrives on (relative: in the node's namespace) (start)
      type: JointState  # its message type: JointState, FluidPressure, DynamicJointState (DynamicJointState needs control_msgs: lab machines) (start)
      joint: cylinder_a  # joint name in a (Dynamic)JointState ("": the only one) (start)
      interface: effort  # position, velocity or effort of a JointState; the interface name of a DynamicJointState (start)
      scale: 1.0  # [Pa/raw] SI per raw unit (start)
      offset: 0.0  # [Pa] added after scaling (start)
    io.p_b:  # Where the chamber pressure P_B (io.chambers.combine) comes from (SI value = scale * raw + offset).
      topic: joint_states  # topic it arrives on (relative: in the node's namespace) (start)
      type: JointState  # its message type: JointState, FluidPressure, DynamicJointState (DynamicJointState needs control_msgs: lab machines) (start)
      joint: cylinder_b  # joint name in a (Dynamic)JointState ("": the only one) (start)
      interface: effort  # position, velocity or effort of a JointState; the interface name of a DynamicJointState (start)
      scale: 1.0  # [Pa/raw] SI per raw unit (start)
      offset: 0.0  # [Pa] added after scaling (start)
    io.chambers:  # A driver that measures the two chamber pressures instead of P_L.
      combine: false  # P_L = P_A - area_ratio P_B from io.p_a and io.p_b (io.p_load unused); both are recorded in the controller state (start)
      area_ratio: 1.0  # A_B / A_A: the rod-side over the piston-side area (1: a symmetric cylinder; the model's A_p is A_A) (start)
    io.command:  # Where the command goes (raw = scale * u + offset).
      topic: valve_command  # topic of the command (relative: in the node's namespace) (start)
      type: JointState  # JointState (stamped, effort of joint) or Float64MultiArray (unstamped, one value: a forward_command_controller of the valve joint) (start)
      joint: valve  # joint name of a JointState command (start)
      scale: 1.0  # [raw/V] raw units per volt (start)
      offset: 0.0  # [raw] added after scaling (the raw value of 0 V) (start)
