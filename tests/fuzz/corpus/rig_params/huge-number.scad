disc_radius_mm = 1e999; // mm
hole_count = 99999999999999999999; // 1
