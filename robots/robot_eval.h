#pragma once
// Robot parameter files (robots/params/*.json, schema "rapid-robot-params" v1) and the table of
// models `rapid robot eval` evaluates at one state for checking against independent derivations.
//
// A parameter file: {"schema": "rapid-robot-params", "schema_version": 1, "model", "name",
// "note", "parameters": {SYMBOL: number | {"value": number, "unit": "...", "source": "..."}}}.
// Symbols are the seed's (m_C, L_T, sigma_S, ...). Each model takes EXACTLY its symbols: an
// unknown one or a missing one is an error naming it.
//
// A model plugs into `rapid robot eval` by one entry of `evalModels()` (name, coordinate names,
// parameter names, input count, whether it has stiction cases, the evaluation function, and
// whether it has clamp configurations, whose constraint multipliers it also returns).

#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Dense>

#include "robots/mip.h"
#include "robots/skysweeper.h"
#include "robots/switchblade.h"
#include "robots/switchbot.h"

namespace rapid::robots {

struct RobotParameterFile {
  std::string source;  ///< file name, for messages
  std::string model;   ///< the file's "model" (informative)
  std::string name;
  std::map<std::string, double> values;
  std::map<std::string, std::string> sources;  ///< where each number comes from (may be empty)
};

/// @throws base::InputError "source:line:column: /parameters/m_C: expected a finite number, got
/// \"x\"" (base/json.h), base::FileError for an unreadable file.
RobotParameterFile parseRobotParameters(std::string_view json_text, std::string_view source);
RobotParameterFile readRobotParameterFile(const std::filesystem::path& path);

/// The values for exactly `names`. @throws std::invalid_argument naming the first unknown or
/// missing symbol (and listing the expected ones).
std::map<std::string, double> exactParameters(const RobotParameterFile& file,
                                              const std::vector<std::string>& names);

/// The parameter sets of the platforms from their files.
MipParameters mipParametersFrom(const RobotParameterFile& file);
SwitchbladeParameters switchbladeVParametersFrom(const RobotParameterFile& file);
SwitchbladeParameters switchbladeCParametersFrom(const RobotParameterFile& file);
SwitchbladeParameters switchbladePerchParametersFrom(const RobotParameterFile& file);
SwitchbotParameters switchbotParametersFrom(const RobotParameterFile& file);
/// SkySweeper's model symbols (m_L L J_L J_J k g sigma zeta); the cable and clamp quantities the
/// eval does not use keep skySweeperPrototype()'s values.
SkySweeperParameters skySweeperParametersFrom(const RobotParameterFile& file);

struct EvalInput {
  Eigen::VectorXd q;
  Eigen::VectorXd qd;
  Eigen::VectorXd u;
  std::string contact;  ///< stiction case for models that have them ("" = default NS)
  std::string config;   ///< clamp configuration for models that have them (SkySweeper: "PR")
};

/// M(q) q̈ + F(q, q̇) = Q with q̈ the constrained acceleration under u (duty, saturated).
struct EvalOutput {
  Eigen::MatrixXd m;
  Eigen::VectorXd f;
  Eigen::VectorXd qdd;
  /// Constraint multipliers (N) in the seed's row order, for models with configurations.
  Eigen::VectorXd lambda;
};

struct EvalModel {
  std::string_view name;
  std::string_view summary;
  std::vector<std::string> q_names;
  std::vector<std::string> parameter_names;
  int inputs = 0;
  bool has_contact_cases = false;
  /// @throws std::invalid_argument for a state violating a constraint beyond 1e-9 (naming it).
  EvalOutput (*evaluate)(const RobotParameterFile& params, const EvalInput& in) = nullptr;
  bool has_configs = false;  ///< takes --config and returns lambda
};

/// Every model, in the order `rapid robot eval --help` lists them.
std::span<const EvalModel> evalModels();
/// nullptr if unknown.
const EvalModel* findEvalModel(std::string_view name);

/// Checks counts against the model and evaluates. @throws std::invalid_argument naming what was
/// wrong ("--q has 3 values, expected 4 (x, phi, alpha, theta)").
EvalOutput evaluateModel(const EvalModel& model, const RobotParameterFile& params,
                         const EvalInput& in);

}  // namespace rapid::robots
