// The three-jaw chuck coupling (a Jacobs-style keyless drill chuck holding 1.0-6.35 mm shafts),
// simplified: body, tapered nose, three jaws 120 degrees apart meeting at the axis, and a rear
// bore that takes the rig's shaft. Axis along +x, rear face at x = 0.
include <rapid_params.scad>
use <lib.scad>

$fn = 64;

nose_len = chuck_body_length_mm * 0.35;
rear_bore_depth = 12;

module chuck() {
  difference() {
    union() {
      along_x() cylinder(d = chuck_body_diameter_mm, h = chuck_body_length_mm - nose_len);
      translate([chuck_body_length_mm - nose_len, 0, 0])
        along_x() cylinder(d1 = chuck_body_diameter_mm, d2 = chuck_nose_diameter_mm, h = nose_len);
      // Jaws: three bars protruding from the nose, inner faces at the largest grip radius.
      for (i = [0 : 2]) {
        rotate([120 * i, 0, 0])
          translate([chuck_body_length_mm - 1, -1.5, chuck_max_grip_mm / 2])
            cube([6, 3, chuck_nose_diameter_mm / 2 - chuck_max_grip_mm / 2 - 1]);
      }
    }
    translate([-1, 0, 0]) along_x() cylinder(d = shaft_diameter_mm, h = rear_bore_depth + 1);
    translate([chuck_body_length_mm - 15, 0, 0]) along_x() cylinder(d = chuck_max_grip_mm, h = 30);
  }
}

chuck();
