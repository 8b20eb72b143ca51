"""The linear twin's output names (:mod:`.twin`), as data: reading them imports no kernel."""

#: The twin's indices: each is the twin of the full model's index without ``twin_``.
TWIN_NAMES = ("twin_road_damage", "twin_ride_rms", "twin_ride_rms_w", "twin_dlc_f",
              "twin_dlc_r", "twin_road_stress_f", "twin_road_stress_r", "twin_travel_rms_f",
              "twin_travel_rms_r")
#: Full-model index -> its twin's output.
TWIN_OF = {name[len("twin_"):]: name for name in TWIN_NAMES}
