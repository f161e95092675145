// Motor adapter plate, face-mounted screws (Fig. 5.3, centre): the motor's front face screws to
// the plate on its screw circle; the pilot boss centres it on the chuck axis.
include <rapid_params.scad>
use <lib.scad>

$fn = 48;

module adapter_face() {
  difference() {
    standing_plate(adapter_width_mm, adapter_thickness_mm, adapter_height_mm, 10, block_screw_mm);
    translate([-adapter_thickness_mm, 0, shaft_height_mm])
      along_x() cylinder(d = motor_pilot_mm, h = 3 * adapter_thickness_mm);
    for (i = [0 : 3]) {
      translate([-adapter_thickness_mm, 0, shaft_height_mm]) rotate([90 * i + 45, 0, 0])
        translate([0, motor_face_screw_circle_mm / 2, 0])
          along_x() cylinder(d = motor_face_screw_mm, h = 3 * adapter_thickness_mm, $fn = 16);
    }
  }
}

adapter_face();
