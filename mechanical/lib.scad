// Shared helpers for the RAPID CAD sources. `use <lib.scad>` (modules only; parameters come from
// rapid_params.scad, which every part `include`s).

// Regular hexagonal prism, `af` across flats, height `h`, axis z, base on z = 0.
module hex_prism(af, h) {
  cylinder(d = af / cos(30), h = h, $fn = 6);
}

// Hexagonal prism with a round bore of diameter `bore` (a nut).
module hex_nut(af, h, bore) {
  difference() {
    hex_prism(af, h);
    translate([0, 0, -1]) cylinder(d = bore, h = h + 2);
  }
}

// Rotates children so that their +z axis points along +x (radial parts, the shaft).
module along_x() {
  rotate([0, 90, 0]) children();
}

// A vertical plate standing on the base: `w` across (y), `t` thick along the shaft (x), `h` tall,
// with a foot `foot` deep on both sides carrying two screw holes `screw` in diameter.
module standing_plate(w, t, h, foot, screw) {
  difference() {
    union() {
      translate([-t / 2, -w / 2, 0]) cube([t, w, h]);
      translate([-t / 2 - foot, -w / 2, 0]) cube([t + 2 * foot, w, 6]);
    }
    for (sx = [-1, 1], sy = [-1, 1]) {
      translate([sx * (t / 2 + foot / 2), sy * (w / 2 - 8), -1]) cylinder(d = screw, h = 8, $fn = 24);
    }
  }
}
