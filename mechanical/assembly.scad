// The whole rig, for viewing (not rendered in CI: touching parts make a non-manifold union).
// Along the shaft (x): motor adapter plate, chuck, bearing block, disc with bolts, bearing block.
include <rapid_params.scad>
use <disc.scad>
use <bolt_with_nuts.scad>
use <shaft_hub.scad>
use <bearing_block.scad>
use <chuck.scad>
use <base.scad>
use <adapter_face.scad>

show_nuts = 3;  // nuts per bolt shown, 0..nuts_per_bolt_max

block1_x = base_length_mm / 2 - bearing_spacing_mm / 2;
block2_x = base_length_mm / 2 + bearing_spacing_mm / 2;
shaft_x0 = base_length_mm / 2 - shaft_length_mm / 2;
y0 = base_width_mm / 2;
z0 = base_thickness_mm;

color("silver") base();
// Bearing seats face the disc: the second block is mirrored.
color("steelblue") translate([block1_x, y0, z0]) bearing_block();
color("steelblue") translate([block2_x, y0, z0]) mirror([1, 0, 0]) bearing_block();
translate([shaft_x0, y0, z0 + shaft_height_mm]) {
  color("lightgray") shaft_hub();
  // The disc sits against the hub flange, midway along the shaft.
  translate([shaft_length_mm / 2 - disc_thickness_mm / 2, 0, 0]) rotate([0, 90, 0]) {
    color("gainsboro") disc();
    color("dimgray") translate([0, 0, disc_thickness_mm / 2])
      for (i = [0 : hole_count - 1]) rotate([0, 0, 360 / hole_count * i]) bolt_with_nuts(show_nuts);
  }
  // The chuck's rear bore takes the first 12 mm of the shaft; its jaws face the motor (-x).
  color("goldenrod") translate([12, 0, 0]) mirror([1, 0, 0]) chuck();
}
// The motor bolts to the far side of the adapter plate, its shaft reaching into the jaws.
color("orange") translate([14, y0, z0]) adapter_face();
