// The inertial disc: aluminium, a bore for the shaft, three axial M3 holes for the clamping
// hub's flange, and `hole_count` blind radial M8 holes (tap drill shown; threads not modelled)
// into which the bolts screw until they bottom out at r = disc_radius - hole_depth.
include <rapid_params.scad>
use <lib.scad>

$fn = 64;

module disc() {
  difference() {
    cylinder(r = disc_radius_mm, h = disc_thickness_mm);
    translate([0, 0, -1]) cylinder(d = disc_bore_mm, h = disc_thickness_mm + 2);
    for (i = [0 : 2]) {
      rotate([0, 0, 120 * i + 30]) translate([hub_screw_circle_mm / 2, 0, -1])
        cylinder(d = hub_screw_mm, h = disc_thickness_mm + 2, $fn = 24);
    }
    for (i = [0 : hole_count - 1]) {
      rotate([0, 0, 360 / hole_count * i])
        translate([disc_radius_mm - hole_depth_mm, 0, disc_thickness_mm / 2])
          along_x() cylinder(d = hole_tap_drill_mm, h = hole_depth_mm + 1, $fn = 32);
    }
  }
}

disc();
