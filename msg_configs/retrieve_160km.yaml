# Retrieval of the paper's subsatellite at 160 km (issue 9): 1 km -> 950 m at 0.03 m/s, then held.
# Retrieval shortens the tether, so C_i = C_D A rho R^2 / (2 m l) grows; below l = 876 m the day arc has no
# steady angle at all, and a retrieval to 900 m already crosses the horizontal for every reel rate
# (README, "Deployment and retrieval"). The defaults of everything else are the paper's (paper_fig4).
/**:
  ros__parameters:
    earth_radius_km: 6378.0
    altitude_km: 160.0
    drag_coefficient: 2.2
    area_m2: 1.0
    mass_kg: 20.0
    density_model: two_level
    rho_day_kg_m3: 1.1177e-9
    rho_night_kg_m3: 1.04e-9
    tether_length_m: 1000.0
    length_law: rate
    length_rate_m_s: -0.03
    length_min_m: 950.0
    orbits: 2.0
