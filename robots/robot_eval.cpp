#include "robots/robot_eval.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "base/json.h"
#include "base/numeric.h"
#include "robots/lagrangian_switched.h"

namespace rapid::robots {

namespace {

using base::kPi;
constexpr double kTolerance = 1e-9;  // the holonomic-constraint tolerance

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

namespace {

RobotParameterFile fromDocument(const base::JsonDocument& doc) {
  const base::JsonValue root = doc.root().object();
  root.onlyKeys({"schema", "schema_version", "model", "name", "note", "parameters"});
  if (const auto schema = root.find("schema")) {
    if (schema->string() != "rapid-robot-params") schema->fail("\"rapid-robot-params\"");
  }
  if (const auto version = root.find("schema_version")) {
    (void)version->integer(base::Range::closed(1, 1));
  }
  RobotParameterFile f;
  f.source = doc.source();
  if (const auto model = root.find("model")) f.model = model->string();
  if (const auto name = root.find("name")) f.name = name->string();
  if (const auto note = root.find("note")) (void)note->string();
  const base::JsonValue params = root.at("parameters", "an object of symbols").object();
  for (const auto& [symbol, entry] : params.members()) {
    if (entry.json().is_object()) {
      // {"value": number, "unit": "...", "source": "..."}
      entry.onlyKeys({"value", "unit", "source"});
      f.values[symbol] = entry.at("value", "a finite number").number();
      if (const auto unit = entry.find("unit")) (void)unit->string();
      if (const auto src = entry.find("source")) f.sources[symbol] = src->string();
    } else {
      f.values[symbol] = entry.number();
    }
  }
  return f;
}

}  // namespace

RobotParameterFile parseRobotParameters(std::string_view text, std::string_view source) {
  const base::JsonDocument doc(text, std::string(source));
  return fromDocument(doc);
}

RobotParameterFile readRobotParameterFile(const std::filesystem::path& path) {
  const auto doc = base::readJsonFile(path);
  return fromDocument(doc);
}

std::map<std::string, double> exactParameters(const RobotParameterFile& file,
                                              const std::vector<std::string>& names) {
  for (const auto& [symbol, value] : file.values) {
    bool known = false;
    for (const auto& n : names) known = known || n == symbol;
    if (!known) {
      throw std::invalid_argument(file.source + ": /parameters/" + symbol +
                                  ": unknown parameter '" + symbol + "' (expected exactly " +
                                  joined(names) + ")");
    }
  }
  std::map<std::string, double> out;
  for (const auto& n : names) {
    const auto it = file.values.find(n);
    if (it == file.values.end()) {
      throw std::invalid_argument(file.source + ": /parameters: missing parameter '" + n +
                                  "' (expected exactly " + joined(names) + ")");
    }
    out[n] = it->second;
  }
  return out;
}

namespace {

const std::vector<std::string> kMipNames{"m_C", "m_W", "r",     "L_C",  "J_W",
                                         "J_C", "J_M", "sigma", "zeta", "g"};
const std::vector<std::string> kVNames{"m_S",     "m_C",    "m_T",     "J_S",   "J_C",
                                       "J_T",     "L_C",    "L_T",     "r",     "g",
                                       "sigma_S", "zeta_S", "sigma_T", "zeta_T"};
const std::vector<std::string> kCNames{"m_S", "m_C",     "m_T",    "J_S",     "J_C",
                                       "J_T", "L_C",     "L_T",    "L_0",     "r",
                                       "g",   "sigma_S", "zeta_S", "sigma_T", "zeta_T"};
const std::vector<std::string> kPerchNames{
    "m_S", "m_T", "m_C", "J_S",     "J_T",    "J_C",     "J_SM",   "J_TM", "r",  "rho",
    "L_T", "L_C", "g",   "sigma_S", "zeta_S", "sigma_T", "zeta_T", "mu_k", "c_T"};
const std::vector<std::string> kSwitchbotNames{
    "m_P", "m_L", "m_U", "m_B", "J_P",     "J_L",    "J_U",     "J_B",    "L_L",     "L_K",   "L_U",
    "L_H", "L_B", "r",   "g",   "sigma_P", "zeta_P", "sigma_K", "zeta_K", "sigma_H", "zeta_H"};
const std::vector<std::string> kSkySweeperNames{"m_L", "L", "J_L",   "J_J",
                                                "k",   "g", "sigma", "zeta"};

/// p.validate(), its message prefixed with the file it came from.
template <class Parameters>
Parameters validatedFrom(const RobotParameterFile& file, Parameters p) {
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(file.source + ": " + e.what());
  }
  return p;
}

SwitchbladeParameters switchbladeFrom(const RobotParameterFile& file,
                                      const std::vector<std::string>& names) {
  const auto v = exactParameters(file, names);
  auto get = [&](const char* n) {
    const auto it = v.find(n);
    return it == v.end() ? 0.0 : it->second;
  };
  SwitchbladeParameters p;
  p.name = file.name.empty() ? file.source : file.name;
  p.m_S = get("m_S");
  p.m_C = get("m_C");
  p.m_T = get("m_T");
  p.J_S = get("J_S");
  p.J_C = get("J_C");
  p.J_T = get("J_T");
  p.J_SM = get("J_SM");
  p.J_TM = get("J_TM");
  p.L_C = get("L_C");
  p.L_T = get("L_T");
  p.L_0 = get("L_0");
  p.r = get("r");
  p.rho = get("rho");
  p.g = get("g");
  p.sigma_S = get("sigma_S");
  p.zeta_S = get("zeta_S");
  p.sigma_T = get("sigma_T");
  p.zeta_T = get("zeta_T");
  p.mu_k = get("mu_k");
  p.c_T = get("c_T");
  return validatedFrom(file, std::move(p));
}

}  // namespace

MipParameters mipParametersFrom(const RobotParameterFile& file) {
  const auto v = exactParameters(file, kMipNames);
  MipParameters p;
  p.name = file.name.empty() ? file.source : file.name;
  p.chassis_mass_kg = v.at("m_C");
  p.wheel_mass_kg = v.at("m_W");
  p.wheel_radius_m = v.at("r");
  p.chassis_com_m = v.at("L_C");
  p.wheel_inertia_kgm2 = v.at("J_W");
  p.chassis_inertia_kgm2 = v.at("J_C");
  p.rotor_inertia_kgm2 = v.at("J_M");
  p.motor.stall_torque_nm = v.at("sigma");
  p.motor.backemf_damping_nm_s = v.at("zeta");
  p.gravity_mps2 = v.at("g");
  p.motor_count = 2;
  p.supply_v = 11.1;  // informative only: σ is given directly
  return validatedFrom(file, std::move(p));
}

SwitchbladeParameters switchbladeVParametersFrom(const RobotParameterFile& file) {
  return switchbladeFrom(file, kVNames);
}
SwitchbladeParameters switchbladeCParametersFrom(const RobotParameterFile& file) {
  return switchbladeFrom(file, kCNames);
}
SwitchbladeParameters switchbladePerchParametersFrom(const RobotParameterFile& file) {
  return switchbladeFrom(file, kPerchNames);
}

SwitchbotParameters switchbotParametersFrom(const RobotParameterFile& file) {
  const auto v = exactParameters(file, kSwitchbotNames);
  SwitchbotParameters p;
  p.name = file.name.empty() ? file.source : file.name;
  p.m_P = v.at("m_P");
  p.m_L = v.at("m_L");
  p.m_U = v.at("m_U");
  p.m_B = v.at("m_B");
  p.J_P = v.at("J_P");
  p.J_L = v.at("J_L");
  p.J_U = v.at("J_U");
  p.J_B = v.at("J_B");
  p.L_L = v.at("L_L");
  p.L_K = v.at("L_K");
  p.L_U = v.at("L_U");
  p.L_H = v.at("L_H");
  p.L_B = v.at("L_B");
  p.r = v.at("r");
  p.g = v.at("g");
  p.sigma_P = v.at("sigma_P");
  p.zeta_P = v.at("zeta_P");
  p.sigma_K = v.at("sigma_K");
  p.zeta_K = v.at("zeta_K");
  p.sigma_H = v.at("sigma_H");
  p.zeta_H = v.at("zeta_H");
  return validatedFrom(file, std::move(p));
}

SkySweeperParameters skySweeperParametersFrom(const RobotParameterFile& file) {
  const auto v = exactParameters(file, kSkySweeperNames);
  SkySweeperParameters p = skySweeperPrototype();
  p.name = file.name.empty() ? file.source : file.name;
  p.link_mass_kg = v.at("m_L");
  p.half_length_m = v.at("L");
  p.link_inertia_kgm2 = v.at("J_L");
  p.shaft_inertia_kgm2 = v.at("J_J");
  p.spring_nm_per_rad = v.at("k");
  p.gravity_mps2 = v.at("g");
  p.stall_torque_nm = v.at("sigma");
  p.backemf_damping_nm_s = v.at("zeta");
  return validatedFrom(file, std::move(p));
}

namespace {

void requireSmall(double residual, const std::string& what) {
  if (!(std::abs(residual) <= kTolerance)) {
    throw std::invalid_argument("the state violates " + what + " by " + std::to_string(residual) +
                                " (tolerance 1e-9)");
  }
}

/// M, F of the full system and q̈ under constant rows `a` (+ stiction modes for perching).
EvalOutput constrainedEval(const SwitchedSystem& plant, const EvalInput& in,
                           const std::vector<SwitchMode>& modes) {
  EvalOutput out;
  plant.system().massAndBias(in.q, in.qd, out.m, out.f);
  SwitchedState s;
  s.q = in.q;
  s.qd = in.qd;
  s.modes = modes;
  out.qdd = plant.motion(s, in.q, in.qd, in.u, Eigen::VectorXd(0)).qdd;
  return out;
}

EvalOutput evalMip(const RobotParameterFile& params, const EvalInput& in) {
  const MipModel model(mipParametersFrom(params));
  const ReducedSystem& red = model.reduced();
  const Eigen::VectorXd q = red.fullPositions(in.q), qd = red.fullVelocities(in.qd);
  const auto& t = red.velocityMap();
  EvalOutput out;
  Eigen::MatrixXd m;
  Eigen::VectorXd f;
  model.system().massAndBias(q, qd, m, f);
  out.m = t.transpose() * m * t;  // in (φ, θ): T = S S_r⁻¹ (section 3.1)
  out.f = t.transpose() * f;
  Eigen::VectorXd x(4);
  x << in.q, in.qd;
  out.qdd = red.stateDerivative(x, in.u).tail(2);
  return out;
}

EvalOutput evalSwitchbladeV(const RobotParameterFile& params, const EvalInput& in) {
  const SwitchbladeBalanceModel model(switchbladeVParametersFrom(params), BalanceMode::kV);
  const double r = model.parameters().r;
  requireSmall(in.q(0) + r * in.q(1), "the no-slip constraint x + r phi = 0 (eq. 2.25)");
  requireSmall(in.qd(0) + r * in.qd(1), "its rate xd + r phid = 0");
  return constrainedEval(model.plant(), in, std::vector<SwitchMode>(1));  // tread contact open
}

EvalOutput evalSwitchbladePerch(const RobotParameterFile& params, const EvalInput& in) {
  const SwitchbladePerchModel model(switchbladePerchParametersFrom(params));
  const auto& p = model.parameters();
  requireSmall(in.q(0) + p.r * (in.q(1) - in.q(2)) + p.rho * (kPi / 2 - in.q(2)),
               "the no-slip constraint w + r(phi - alpha) + rho(pi/2 - alpha) = 0 (eq. 2.37)");
  requireSmall(in.qd(0) + p.r * in.qd(1) - (p.r + p.rho) * in.qd(2), "its rate (A_1 qd = 0)");
  std::vector<SwitchMode> modes =
      SwitchbladePerchModel::modesOf(in.contact.empty() ? "NS" : in.contact);
  const double rel[2] = {in.qd(1) - in.qd(2), in.qd(2) - in.qd(3)};
  const char* what[2] = {"stiction T needs phid = alphad (A_2 qd = 0)",
                         "stiction C needs alphad = thetad (A_3 qd = 0)"};
  for (int i = 0; i < 2; ++i) {
    if (modes[static_cast<std::size_t>(i)].engaged) {
      requireSmall(rel[i], what[i]);
    } else {
      modes[static_cast<std::size_t>(i)].sign = (rel[i] > 0) - (rel[i] < 0);  // sgn of eq. 2.34
    }
  }
  return constrainedEval(model.plant(), in, modes);
}

EvalOutput evalSwitchbot4(const RobotParameterFile& params, const EvalInput& in) {
  const Switchbot4Model model(switchbotParametersFrom(params));
  const double r = model.parameters().r;
  requireSmall(in.q(0) + r * in.q(1), "the no-slip constraint x + r phi = 0 (eq. 2.46)");
  requireSmall(in.qd(0) + r * in.qd(1), "its rate xd + r phid = 0");
  return constrainedEval(model.plant(), in, std::vector<SwitchMode>(1));  // not kneeling
}

EvalOutput evalSwitchbot7(const RobotParameterFile& params, const EvalInput& in) {
  const Switchbot7Model model(switchbotParametersFrom(params));
  const Eigen::Vector2d res = model.constraintResidual(in.q);
  requireSmall(res(0), "the left-pulley ground contact (eq. 2.56 before differentiation)");
  requireSmall(res(1), "the left-pulley no-slip constraint (eq. 2.57)");
  DofMatrix a;
  DofVector b;
  model.constraint().evaluate(in.q, in.qd, a, b);
  const Eigen::VectorXd rate = a * in.qd;
  requireSmall(rate(0), "the left-pulley ground contact's rate (A_y qd = 0)");
  requireSmall(rate(1), "the left-pulley no-slip rate (A_x qd = 0)");
  return constrainedEval(model.plant(), in, {});
}

/// SkySweeper in one clamp configuration (section 2.5): the full M, F of eq. 2.62 and the
/// constrained q̈ of eq. 2.65 completed with Ṡν, without the cable's rolling resistance (not part
/// of the seed's model), and the multipliers in the seed's row order.
EvalOutput evalSkySweeper(const RobotParameterFile& params, const EvalInput& in) {
  const SkySweeperModel model(skySweeperParametersFrom(params));
  const ClampConfig c = parseClampConfig(in.config);
  const SkyVec q = in.q, qd = in.qd;
  const ConstraintLayout layout = constraintLayout(c);
  const SkyRows a = model.constraintMatrix(c, q);
  for (int i = 0; i < layout.count; ++i) {
    const ConstraintRow& row = layout.rows[static_cast<std::size_t>(i)];
    const std::string clamp = "clamp " + std::to_string(row.clamp + 1);
    // A pivot's x is wherever it closed: only its rate is a condition on the state.
    if (!row.horizontal) {
      requireSmall(model.clampPosition(row.clamp, q).y(),
                   clamp + " on the cable (height 0, section 2.5)");
    }
    requireSmall(a.row(i).dot(qd), clamp + (row.horizontal ? "'s horizontal" : "'s vertical") +
                                       " speed 0 (A qd = 0)");
  }
  EvalOutput out;
  out.m = model.massMatrix(q);
  out.f = model.biasForces(q, qd);
  SkySweeperDynamics d;
  try {
    d = model.dynamics(c, q, qd, {in.u(0), false}, false);
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(std::string("the state is singular for ") + clampConfigName(c) +
                                ": " + e.what());
  }
  out.qdd = d.qdd;
  out.lambda = d.lambda;
  return out;
}

const std::vector<EvalModel>& table() {
  static const std::vector<EvalModel> models{
      {"mip",
       "mobile inverted pendulum (section 2.3), reduced coordinates",
       {"phi", "theta"},
       kMipNames,
       1,
       false,
       &evalMip},
      {"switchblade-v",
       "Switchblade V-balancing (section 2.4.1), no slip x + r phi = 0",
       {"x", "phi", "alpha", "theta"},
       kVNames,
       2,
       false,
       &evalSwitchbladeV},
      {"switchblade-perch",
       "Switchblade perching on a step edge (section 2.4.3), stiction case by --contact",
       {"w", "phi", "alpha", "theta"},
       kPerchNames,
       2,
       true,
       &evalSwitchbladePerch},
      {"switchbot4",
       "Switchbot, legs together (section 2.4.4), no slip x + r phi = 0",
       {"x", "phi", "alpha", "gamma", "theta"},
       kSwitchbotNames,
       3,
       false,
       &evalSwitchbot4},
      {"switchbot7",
       "Switchbot, seven DOF with Udwadia-Kalaba constraints (eqs. 2.55-2.61)",
       {"phi_R", "phi_L", "alpha_R", "alpha_L", "gamma_R", "gamma_L", "theta"},
       kSwitchbotNames,
       6,
       false,
       &evalSwitchbot7},
      {"skysweeper",
       "SkySweeper on a cable (section 2.5), clamp configuration by --config (clamp 1, clamp 2: "
       "O open, R rolling, P pivoting)",
       {"x", "y", "theta", "gamma", "alpha"},
       kSkySweeperNames,
       1,
       false,
       &evalSkySweeper,
       true},
  };
  return models;
}

void requireCount(const Eigen::VectorXd& v, std::size_t n, const char* option,
                  const std::vector<std::string>& names) {
  if (static_cast<std::size_t>(v.size()) != n) {
    throw std::invalid_argument(std::string(option) + " has " + std::to_string(v.size()) +
                                " values, expected " + std::to_string(n) +
                                (names.empty() ? "" : " (" + joined(names) + ")"));
  }
  if (!v.allFinite()) throw std::invalid_argument(std::string(option) + " has a non-finite value");
}

}  // namespace

std::span<const EvalModel> evalModels() {
  return table();
}

const EvalModel* findEvalModel(std::string_view name) {
  for (const auto& m : table()) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

EvalOutput evaluateModel(const EvalModel& model, const RobotParameterFile& params,
                         const EvalInput& in) {
  requireCount(in.q, model.q_names.size(), "--q", model.q_names);
  requireCount(in.qd, model.q_names.size(), "--qd", model.q_names);
  requireCount(in.u, static_cast<std::size_t>(model.inputs), "--u", {});
  if (!in.contact.empty() && !model.has_contact_cases) {
    throw std::invalid_argument("--contact: model '" + std::string(model.name) +
                                "' has no stiction cases");
  }
  if (!in.config.empty() && !model.has_configs) {
    throw std::invalid_argument("--config: model '" + std::string(model.name) +
                                "' has no clamp configurations");
  }
  if (model.has_configs) {
    if (in.config.empty()) {
      throw std::invalid_argument("--config XY is required for model '" + std::string(model.name) +
                                  "' (clamp 1 then clamp 2, each O, R or P)");
    }
    (void)parseClampConfig(in.config);  // names the bad letters
  }
  return model.evaluate(params, in);
}

}  // namespace rapid::robots
