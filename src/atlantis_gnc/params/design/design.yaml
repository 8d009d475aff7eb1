# atlantis-design's configuration (atlantis_gnc.core.design.config): the robust acceptance criteria, the
# perturbed models they are checked on, the observer and the constants of its design. SI units, radians.
format: atlantis_gnc/design_config
version: 1
# kalman (the default): a Kalman gain from the sensors' noise and an input process noise, current form
#   (core/design/observer.py), its y_max the tightest of kalman.cross_track_max_grid_m meeting the criteria;
# okid: the identified G, the paper's observer (eq. 31), its y_max the smallest keeping one period of delay
#   margin from the tool's floor (--min-cross-track-max-m), reported against the criteria (--observer okid)
observer: kalman
# designs with these observers are refused (exit 2, unless --force) when they miss the criteria; the others are
# reported. The paper's observer is not refused: on bench/bench_control_model.yaml its design has a disk margin
# of 0.30 and Ms 3.66 on the identified model, and it stays selectable as the paper's controller.
refuse: [kalman]
criteria:                        # on every case below (issue 20)
  min_disk_margin: 0.5           # balanced (skew 0) disk margin alpha: gain 0.6-1.67 and +-28 deg at once
  max_peak_sensitivity: 2.0      # Ms = max |1 / (1 + L)|
perturbations:                   # the models the criteria hold on, one at a time (core/design/perturb.py)
  rudder_gains: [0.6, 1.4]       # rudder effectiveness (the issue's +-40 %)
  yaw_lag_factors: [0.5, 1.5]    # of the identified yaw lag (the issue's +-50 %)
  extra_latencies_s: [0.0, 0.04, 0.06]   # s, beyond the identification's own (the issue's 0-60 ms)
  speeds_mps: [1.0, 1.5, 2.5, 3.0, 3.5]  # m/s (Nomoto: the yaw lag scales as 1/V; below the floor, the gains)
  modelled_latency_s: 0.02       # s, beside every case but the latency ones (the simulated actuator's)
  reference_speed_mps: 2.0       # m/s, the speed the yaw lag was identified at (the design speed)
  frequency_points: 600          # logarithmic grid 1e-3 rad/s to Nyquist
kalman:
  # Bryson delta_max with the Kalman observer, rad (10 deg). A cost on the rudder angle buys the upper gain
  # margin the rudder x1.4 case needs: on bench/bench_control_model.yaml without it no y_max of the grid holds
  # a disk margin of 0.5 there (0.35 at 0.3 m), with it every y_max from 0.1 m does (0.75 at 0.3 m).
  rudder_angle_max_rad: 0.174533
  cross_track_max_grid_m: [0.05, 0.075, 0.1, 0.15, 0.2, 0.3, 0.5, 0.8, 1.0]   # tightest first
  # the GPS's slow error as a Gauss-Markov state of the observer (core/control/disturbance.py gps_error; its std and
  # correlation are noise.gps_slow_m and noise.gps_slow_correlation_s): the controller then regulates the boat's
  # estimated position, not the fix (atlantis-design --gps-error-state / --no-gps-error-state)
  gps_error_state: false
  gps_error_limit_m: 2.0         # m, the clamp of its estimate
  noise:
    gps_white_m: 0.1             # m per fix: a DGPS/SBAS receiver's epoch noise (params/plants/noisy-gps.yaml: 0.3)
    gps_slow_m: 0.36             # m, the slow error (the paper's navigation sensor error): white without the GPS-error state
    # s, the slow error's correlation time in the GPS-error state's design (unused without the state). Tuned, not the
    # physical 30-120 s: on seeds 91-93 (nominal-2, noisy-gps-0.3, long-correlation, 300 s runs) the mean TSE rms
    # was 0.267 m at 0.5 s, 0.266 at 1, 0.272 at 2, 0.278 at 3, 0.289 at 5, 0.312 at 10, 0.342 at 20, 0.361 at 30,
    # 0.39 at 60 (lqg_kalman 0.283); after main's anti-windup (propagation up to the stops) 0.248 at 1, 0.261 at 3,
    # 0.404 at 30 (lqg_kalman 0.286). With the physical time the state holds the fix's error at the line's start
    # for minutes, a TSE offset that the TSE std does not show (bench/bench_envelope.py's tse_rms_m)
    gps_slow_correlation_s: 1.0
    gps_velocity_mps: 0.04       # m/s per axis (u-blox F9P / Garmin 16x: 0.05)
    rudder_angle_rad: 0.003491   # 0.2 deg, the rudder sensor
    input_noise_rad_s: 0.1       # rad/s, the rudder-rate input noise: the loop-transfer-recovery knob
    course_noise_rad: 0.01       # rad per sample: course disturbances (waves' sway, a varying current)
    rudder_trim_walk_rad_per_sqrt_s: 0.000873  # 0.05 deg/sqrt(s), the trim's random walk
    design_speed_mps: 2.0        # m/s, where the noises are normalized
