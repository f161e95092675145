// A bearing block (two are used, identical): a plate standing on the base holding one 608
// bearing at shaft height, with a clearance hole for the shaft behind the bearing seat.
include <rapid_params.scad>
use <lib.scad>

$fn = 64;

block_height_mm = shaft_height_mm + bearing_od_mm / 2 + 10;

module bearing_block() {
  difference() {
    standing_plate(block_width_mm, block_thickness_mm, block_height_mm, 10, block_screw_mm);
    // Bearing seat (press fit) from the disc side, shaft clearance through the rest.
    translate([-block_thickness_mm / 2 + (block_thickness_mm - bearing_width_mm), 0, shaft_height_mm])
      along_x() cylinder(d = bearing_od_mm, h = bearing_width_mm + 1);
    translate([-block_thickness_mm / 2 - 1, 0, shaft_height_mm])
      along_x() cylinder(d = shaft_diameter_mm + 4, h = block_thickness_mm + 2);
  }
}

bearing_block();
