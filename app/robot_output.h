#pragma once
// What `rapid sim switchblade|switchbot` writes: the trajectory CSV, a self-contained HTML
// animation (stick figure of the bodies, in the spirit of Appendix C) and the JSON summary of a
// robots::ScenarioResult. Also where the committed parameter files live.

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "robots/switched_sim.h"

namespace rapid::app {

/// Rows of a matrix as nested JSON arrays; a vector as one array.
nlohmann::json matrixJson(const Eigen::MatrixXd& m);
nlohmann::json vectorJson(const Eigen::VectorXd& v);

/// The shipped robot parameter files: <data>/robots (app/data_dir.h), the installed copy of
/// robots/params.
std::string defaultParamsDir();

/// t_s, q (names from the result, rad or m), q̇, u, reference q*, modes; 100 Hz rows.
std::string scenarioCsv(const robots::ScenarioResult& r);
/// Canvas animation of the result's skeleton polylines (25 frames per second).
std::string scenarioAnimationHtml(const robots::ScenarioResult& r);
/// A self-contained HTML page (no network) that plays `data["frames"]` on a 720x480 canvas at
/// 25 frames per second, with play/pause and a seek bar; the one page every `rapid sim
/// --animate` writes. `draw_script` defines `function draw()`, which draws D.frames[i] on the
/// context g of canvas c; `legend` is the HTML paragraph below the canvas. The data is embedded
/// so that no string in it can end the script ("</" is written "<\/").
std::string animationPage(std::string_view title, std::string_view legend,
                          const nlohmann::json& data, std::string_view draw_script);
/// Summary: system, scenario, end condition, reached, reason, metrics, counts.
nlohmann::ordered_json scenarioSummary(const robots::ScenarioResult& r);

}  // namespace rapid::app
