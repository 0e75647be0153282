# The paper's numerical example and Fig. 4 (ROS 2 parameter file; also read by `tether-sim --scenario`).
# h = 160 km, rho2 = 1.04e-9 kg/m^3, C_D = 2.2, A = 1 m^2, m = 20 kg, l = 1000 m (C_D A/(m l) = 1.1e-4).
# The paper does not give the day density rho1: 1.1177e-9 kg/m^3 (rho1/rho2 = 1.0747) is the middle of the
# band of rho1 for which the libration first crosses the horizontal during the ninth orbit (README, "Fig. 4").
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
