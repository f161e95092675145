#pragma once
// How `rapid sim mip` presents a simulated trajectory (robots/mip_sim.h computes it): the
// trajectory as CSV and a self-contained HTML animation.

#include <string>

#include "robots/mip.h"
#include "robots/mip_sim.h"

namespace rapid::app {

/// CSV with a header, one row per control period; units in the column names.
std::string mipTrajectoryCsv(const robots::MipSimResult& result);

/// Self-contained HTML with a canvas animation (wheel, chassis, centres of mass, control
/// effort), in the spirit of Appendix C; 25 frames per second.
std::string mipAnimationHtml(const robots::MipSimResult& result,
                             const robots::MipParameters& parameters);

}  // namespace rapid::app
