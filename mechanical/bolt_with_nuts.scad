// One ISO 4017 hex bolt screwed into a radial hole, with `n_nuts` ISO 4032 nuts stacked against
// its head, placed where it sits on the rig: along +x from the bolt tip at
// r = disc_radius - hole_depth (the shaft axis is z). The threaded shank and the nut bores are
// drawn at the thread's pitch diameter, the mass-equivalent cylinder that rapid's inertia uses
// (ident/disc_loads.h), so this solid's volume and inertia are exactly what `rapid rig params`
// computes (checked by tests/mechanical/cad_inertia_check.cpp).
include <rapid_params.scad>
use <lib.scad>

n_nuts = nuts_per_bolt_max;  // override with: openscad -D n_nuts=1 ...
$fn = 96;

tip_r = disc_radius_mm - hole_depth_mm;
under_head_r = tip_r + bolt_length_mm;

module bolt_with_nuts(nuts) {
  // The nuts' bores are filled by the shank, so the stack of nuts is drawn as one solid hex prism
  // that the shank runs into: the same solid as separate nuts, without coincident bore surfaces
  // (which CGAL would leave as non-manifold slivers).
  union() {
    translate([tip_r, 0, 0]) along_x() cylinder(d = bolt_pitch_diameter_mm, h = bolt_length_mm);
    translate([under_head_r, 0, 0]) along_x() hex_prism(bolt_head_af_mm, bolt_head_height_mm);
    if (nuts > 0) {
      translate([under_head_r - nuts * nut_height_mm, 0, 0])
        along_x() hex_prism(nut_af_mm, nuts * nut_height_mm);
    }
  }
}

bolt_with_nuts(n_nuts);
