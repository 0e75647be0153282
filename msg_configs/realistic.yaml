# The paper's example (paper_fig4.yaml) as flight software would meet it: the robust law behind a noisy,
# biased, quantised, late tether-angle sensor and a reel encoder, through the Kalman filter of
# tether_sim/control/estimator.py, commanding a winch that lags (first-order, tau = 2 s) with rate and
# acceleration limits (the class of the SEDS / YES2 deployer winches: tenths of m/s reached in seconds).
# Sensor numbers (control/sensor.py): sigma 0.1 deg, bias 0.05 deg, 0.01 deg quantum, 1 Hz, 0.5 s latency.
/**:
  ros__parameters:
    earth_radius_km: 6378.0
    altitude_km: 160.0
    drag_coefficient: 2.2
    area_m2: 1.0
    mass_kg: 20.0
    tether_length_m: 1000.0
    density_model: two_level
    rho_day_kg_m3: 1.1177e-9
    rho_night_kg_m3: 1.04e-9
    orbits: 12.0
    controller: robust
    sensing: realistic
    seed: 0
    sensor_rate_hz: 1.0
    sensor_latency_s: 0.5
    sensor_angle_sigma_deg: 0.1
    sensor_angle_bias_deg: 0.05
    sensor_angle_quantum_deg: 0.01
    sensor_length_sigma_m: 0.001
    sensor_length_quantum_m: 0.001
    reel_lag_s: 2.0
    reel_max_rate_m_s: 0.25
    reel_max_accel_m_s2: 0.05
