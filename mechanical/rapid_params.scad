// RAPID dynamometer: mechanical parameters. THE single source of truth for the CAD sources in
// this folder (they `include <rapid_params.scad>`) and for `rapid rig` (bolt and nut inertia).
//
// Format: a strict subset of OpenSCAD that `rapid` parses (app/rig_params.h). Every line is
// blank, a `//` comment, or exactly
//     name = number; // unit, meaning
// with name in [a-z][a-z0-9_]*, a plain decimal number (optional sign, fraction, exponent), and
// a trailing comment stating the unit. No expressions, no includes, no other statements: the
// reader reports file:line:column for anything else. Lengths are in mm (OpenSCAD's unit),
// densities in kg/m^3, masses in kg.

// ---- Inertial disc (aluminium 6061-T6) ------------------------------------------------------
disc_radius_mm = 26.25;          // mm, outer radius of the inertial disc
disc_thickness_mm = 14;          // mm, axial thickness (room for M8 radial holes, 3 mm walls)
disc_bore_mm = 8;                // mm, bore for the shaft
disc_density_kg_m3 = 2700;       // kg/m^3, aluminium 6061
hole_count = 8;                  // 1, threaded radial holes, equally spaced, in opposite pairs
hole_depth_mm = 10;              // mm, blind depth of each radial hole from the rim; bolts bottom out
hole_tap_drill_mm = 6.8;         // mm, tap drill for M8x1.25 (CAD only; threads are not modelled)
hub_screw_circle_mm = 22;        // mm, circle of the 3 axial M3 screws holding the hub flange
hub_screw_mm = 3.4;              // mm, M3 clearance (disc, hub flange, clamp screw)

// ---- Bolt: ISO 4017 hex bolt M8 x 60, fully threaded, steel ---------------------------------
bolt_thread_d_mm = 8;            // mm, nominal (major) diameter d, CAD only
bolt_pitch_diameter_mm = 7.188;  // mm, d2 of M8x1.25 (ISO 724); threaded shank = cylinder of d2
bolt_length_mm = 60;             // mm, nominal length l, from under the head to the tip
bolt_head_af_mm = 13;            // mm, head width across flats s (ISO 4017)
bolt_head_height_mm = 5.3;       // mm, head height k (ISO 4017)
// ---- Nut: ISO 4032 hex nut M8, style 1, steel ----------------------------------------------
nut_af_mm = 13;                  // mm, width across flats s (ISO 4032)
nut_height_mm = 6.8;             // mm, height m (ISO 4032); nuts sit against the head, stacked
nuts_per_bolt_max = 3;           // 1, nut positions per bolt
steel_density_kg_m3 = 7850;      // kg/m^3, carbon steel
// Masses used for the inertia (the m*r^2 term is scaled to them). These are the ISO-geometry
// values (arithmetic in mechanical/README.md; `rapid rig params` recomputes them); replace them
// with weighed masses for a real rig.
bolt_mass_kg = 0.025202;         // kg, one M8x60 bolt
nut_mass_kg = 0.0056465;         // kg, one M8 nut

// ---- Shaft and bearings -------------------------------------------------------------------
shaft_diameter_mm = 8;           // mm, aluminium shaft
shaft_length_mm = 110;           // mm
bearing_od_mm = 22;              // mm, 608 deep-groove ball bearing outer diameter
bearing_width_mm = 7;            // mm, 608 bearing width
bearing_spacing_mm = 60;         // mm, between the two bearing centres
hub_diameter_mm = 16;            // mm, clamping hub collar on the shaft
hub_length_mm = 10;              // mm, axial length of the collar
hub_flange_diameter_mm = 30;     // mm, flange screwed to the disc face
hub_flange_mm = 4;               // mm, flange thickness
hub_slot_mm = 1.5;               // mm, width of the clamp slot through the collar
shaft_height_mm = 95;            // mm, shaft axis above the base (clears the bolt heads, r = 81.55)

// ---- Bearing blocks -----------------------------------------------------------------------
block_width_mm = 40;             // mm, along the base (across the shaft)
block_thickness_mm = 12;         // mm, along the shaft
block_screw_mm = 4.5;            // mm, clearance holes for M4 screws into the base

// ---- Three-jaw chuck coupling (Jacobs-style keyless chuck, 1.0-6.35 mm) ------------------
chuck_body_diameter_mm = 30;     // mm
chuck_body_length_mm = 40;       // mm
chuck_nose_diameter_mm = 16;     // mm, where the jaws emerge
chuck_max_grip_mm = 6.35;        // mm, largest shaft the jaws hold (1/4 in)

// ---- Base -----------------------------------------------------------------------------------
base_length_mm = 220;            // mm, along the shaft
base_width_mm = 90;              // mm
base_thickness_mm = 8;           // mm

// ---- Motor adapter plates (Fig. 5.3 of the seed) ---------------------------------------------
adapter_width_mm = 60;           // mm, plate width (bolts to the base like a bearing block)
adapter_height_mm = 120;         // mm, plate height above the base
adapter_thickness_mm = 6;        // mm
motor_face_screw_circle_mm = 16; // mm, face-mount screw circle (e.g. Maxon A-max 22: M2 on 16 mm)
motor_face_screw_mm = 2.2;       // mm, face-mount screw clearance
motor_pilot_mm = 10;             // mm, pilot/centring boss clearance on the face mount
motor_housing_mm = 22;           // mm, round motor housing diameter for the clamp plates
clamp_length_mm = 20;            // mm, axial length of the housing clamp
shaft_adapter_bore_mm = 3;       // mm, press-on adapter bore (motor shaft, interference fit)
shaft_adapter_grip_mm = 6;       // mm, round spigot the chuck grips
shaft_adapter_length_mm = 16;    // mm
