disc_radius_mm = 26.25;
