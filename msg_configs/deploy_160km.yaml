# Deployment of the paper's subsatellite at 160 km (issue 9): 900 m -> 1 km at 0.03 m/s, then 1.4 orbits at 1 km.
# At 160 km the day drag parameter C_1 = 2.63 at 1 km grows as 1/l and reaches 3 (no steady angle, the tether
# is blown past the horizontal) at l = 876 m, so deployment from shorter lengths cannot stay bounded here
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
    tether_length_m: 900.0
    length_law: rate
    length_rate_m_s: 0.03
    length_max_m: 1000.0
    orbits: 2.0
