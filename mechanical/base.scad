// The base plate: two bearing blocks and a motor adapter plate screw to it (M4 holes on the
// blocks' foot pattern; slots let the adapter plate slide along the shaft to meet the chuck).
include <rapid_params.scad>
use <lib.scad>

$fn = 24;

// Along the shaft (x): adapter plate, chuck, bearing block 1, disc, bearing block 2.
block1_x = base_length_mm / 2 - bearing_spacing_mm / 2;
block2_x = base_length_mm / 2 + bearing_spacing_mm / 2;

module foot_holes(x, t) {
  for (sx = [-1, 1], sy = [-1, 1]) {
    translate([x + sx * (t / 2 + 5), base_width_mm / 2 + sy * (block_width_mm / 2 - 8), -1])
      cylinder(d = block_screw_mm, h = base_thickness_mm + 2);
  }
}

module base() {
  difference() {
    cube([base_length_mm, base_width_mm, base_thickness_mm]);
    foot_holes(block1_x, block_thickness_mm);
    foot_holes(block2_x, block_thickness_mm);
    // Adapter plate slots (x-adjustable).
    for (sy = [-1, 1]) {
      hull() {
        for (x = [12, 45]) {
          translate([x, base_width_mm / 2 + sy * (adapter_width_mm / 2 - 8), -1])
            cylinder(d = block_screw_mm, h = base_thickness_mm + 2);
        }
      }
    }
  }
}

base();
