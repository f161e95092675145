disc_radius_mm = 2 * 13; // mm
