a = 1; // mm
a = 2; // mm
