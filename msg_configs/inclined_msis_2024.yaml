# The paper's subsatellite on an inclined orbit (issue 9): 51.6 deg, node 0 deg, 180 km, starting at the first
# dawn after 2024-03-20T00:00:00 UTC; NRLMSIS 2.1 along the actual track (latitude, longitude, local time) with
# F10.7 = F10.7a = 150 sfu and Ap = 4 (explicit, nothing downloaded), conical shadow, atmosphere co-rotating
# with the Earth (the cross wind drives the out-of-plane libration phi).
/**:
  ros__parameters:
    earth_radius_km: 6378.0
    altitude_km: 180.0
    drag_coefficient: 2.2
    area_m2: 1.0
    mass_kg: 20.0
    tether_length_m: 1000.0
    density_model: nrlmsis_track
    f107_sfu: 150.0
    f107a_sfu: 150.0
    ap: 4.0
    msis_epoch: "2024-03-20T00:00:00"
    orbit_model: inclined
    inclination_deg: 51.6
    raan_deg: 0.0
    shadow_model: conical
    corotating_atmosphere: true
    orbits: 12.0
