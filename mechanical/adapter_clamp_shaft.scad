// Motor adapter plate with the housing clamp plus a press-on shaft adapter (Fig. 5.3, right),
// for motors whose output shaft the chuck cannot grip: the sleeve presses onto the motor shaft
// (interference fit) and offers a round spigot the chuck can grasp. Both parts in one file,
// the adapter printed beside the plate.
include <rapid_params.scad>
use <lib.scad>
use <adapter_clamp.scad>

$fn = 48;

module shaft_adapter() {
  difference() {
    union() {
      cylinder(d = shaft_adapter_grip_mm + 6, h = shaft_adapter_length_mm / 2);
      cylinder(d = shaft_adapter_grip_mm, h = shaft_adapter_length_mm);
    }
    translate([0, 0, -1]) cylinder(d = shaft_adapter_bore_mm, h = shaft_adapter_length_mm / 2 + 1);
  }
}

adapter_clamp();
translate([40, 0, 0]) shaft_adapter();
