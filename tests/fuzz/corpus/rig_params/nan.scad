disc_radius_mm = nan; // mm
