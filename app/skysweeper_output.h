#pragma once
// What `rapid sim skysweeper` writes: the trajectory CSV, a self-contained HTML animation, and
// the summary (text and JSON).

#include <string>

#include <nlohmann/json.hpp>

#include "robots/skysweeper_sim.h"

namespace rapid::app {

/// CSV with a header, one row per control period; units in the column names; the multipliers
/// of absent constraint rows and eq. 2.68 outside one-clamp phases are empty fields.
std::string skyTrajectoryCsv(const robots::SkySimResult& result);

/// Canvas animation: the cable, both links, the clamps coloured by state (hollow open, blue
/// rolling, red pivoting), the clamp forces as arrows, the spring deflection, the machine state.
std::string skyAnimationHtml(const robots::SkySimResult& result,
                             const robots::SkySweeperParameters& parameters);

/// The summary of docs/skysweeper.md's results table (the section 3.3 comparison included).
nlohmann::ordered_json skySummaryJson(const robots::SkySimResult& result,
                                      const robots::SkySimOptions& options);
std::string skySummaryText(const robots::SkySimResult& result,
                           const robots::SkySimOptions& options);

}  // namespace rapid::app
