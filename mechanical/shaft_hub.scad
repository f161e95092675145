// The aluminium shaft with its clamping hub: a slotted collar, tightened by an M3 screw across
// the slot, with a flange screwed to the disc face by three axial M3 screws. Shaft along +x,
// starting at x = 0 (the chuck end); the hub sits midway between the bearings.
include <rapid_params.scad>
use <lib.scad>

$fn = 48;

hub_x = shaft_length_mm / 2 - disc_thickness_mm / 2 - hub_flange_mm - hub_length_mm;

module hub() {
  difference() {
    union() {
      cylinder(d = hub_diameter_mm, h = hub_length_mm);
      translate([0, 0, hub_length_mm]) cylinder(d = hub_flange_diameter_mm, h = hub_flange_mm);
    }
    translate([0, 0, -1]) cylinder(d = shaft_diameter_mm, h = hub_length_mm + hub_flange_mm + 2);
    // Clamp slot through the collar only, and the clamp screw across it.
    translate([0, -hub_slot_mm / 2, -1]) cube([hub_diameter_mm, hub_slot_mm, hub_length_mm + 1 - 0.001]);
    translate([shaft_diameter_mm / 2 + (hub_diameter_mm - shaft_diameter_mm) / 4, 0, hub_length_mm / 2])
      rotate([90, 0, 0]) cylinder(d = hub_screw_mm, h = hub_diameter_mm + 2, center = true, $fn = 24);
    for (i = [0 : 2]) {
      rotate([0, 0, 120 * i + 30]) translate([hub_screw_circle_mm / 2, 0, hub_length_mm - 1])
        cylinder(d = hub_screw_mm, h = hub_flange_mm + 2, $fn = 24);
    }
  }
}

module shaft_hub() {
  union() {
    along_x() cylinder(d = shaft_diameter_mm, h = shaft_length_mm);
    translate([hub_x, 0, 0]) along_x() hub();
  }
}

shaft_hub();
