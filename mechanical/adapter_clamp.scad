// Motor adapter plate with a clamp for a round motor housing (Fig. 5.3, left): a split ring on
// the plate, closed by a screw across the split.
include <rapid_params.scad>
use <lib.scad>

$fn = 64;

ring_wall = 5;

module housing_clamp() {
  ring_d = motor_housing_mm + 2 * ring_wall;
  difference() {
    union() {
      translate([adapter_thickness_mm / 2 - 0.01, 0, 0]) along_x() cylinder(d = ring_d, h = clamp_length_mm);
      // Clamp ears either side of the split, at the top.
      translate([adapter_thickness_mm / 2 - 0.01, -6, ring_d / 2 - 4]) cube([clamp_length_mm, 12, 10]);
    }
    translate([-1, 0, 0]) along_x() cylinder(d = motor_housing_mm, h = clamp_length_mm + adapter_thickness_mm + 2);
    translate([-1, -1, 0]) cube([clamp_length_mm + adapter_thickness_mm + 2, 2, ring_d]);
    translate([adapter_thickness_mm / 2 + clamp_length_mm / 2, 0, ring_d / 2 + 1])
      rotate([90, 0, 0]) cylinder(d = hub_screw_mm, h = 20, center = true, $fn = 16);
  }
}

module adapter_clamp() {
  difference() {
    union() {
      standing_plate(adapter_width_mm, adapter_thickness_mm, adapter_height_mm, 10, block_screw_mm);
      translate([0, 0, shaft_height_mm]) housing_clamp();
    }
    translate([-adapter_thickness_mm, 0, shaft_height_mm])
      along_x() cylinder(d = motor_housing_mm, h = 3 * adapter_thickness_mm);
  }
}

adapter_clamp();
