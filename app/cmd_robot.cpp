// rapid robot eval: one model (robots/robot_eval.h) at one state, for checking against an
// independent derivation. Models plug in by an entry of robots::evalModels().

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/robot_output.h"
#include "base/error.h"
#include "base/format.h"
#include "robots/robot_eval.h"

namespace rapid::app {

namespace {

std::string joined(const std::vector<std::string>& names, const char* separator) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : separator) + n;
  return s;
}

std::string modelList() {
  std::string s;
  for (const auto& m : robots::evalModels()) {
    s += "  " + std::string(m.name) + ": " + std::string(m.summary) + "\n    q = (" +
         joined(m.q_names, ", ") + "), " + std::to_string(m.inputs) + " input(s)" +
         (m.has_contact_cases ? ", --contact NS|T|C|TC" : "") +
         (m.has_configs ? ", --config XY (lambda in the JSON)" : "") +
         "\n    parameters: " + joined(m.parameter_names, " ") + "\n";
  }
  return s;
}

struct RobotEvalOptions {
  const robots::EvalModel* model = nullptr;
  std::string params_path;
  robots::EvalInput input;
  bool json = false;
};

/// The option's comma-separated numbers, exactly `count` of them. @throws UsageError.
Eigen::VectorXd numberList(const QCommandLineParser& parser, const QCommandLineOption& option,
                           std::size_t count, const std::string& names) {
  const QStringList parts = parser.value(option).split(',', Qt::KeepEmptyParts);
  if (static_cast<std::size_t>(parts.size()) != count) {
    throw UsageError(optionName(option) + " has " + std::to_string(parts.size()) +
                     " values, expected " + std::to_string(count) + " (" + names + ")");
  }
  Eigen::VectorXd v(parts.size());
  for (int i = 0; i < parts.size(); ++i) {
    bool ok = false;
    v(i) = parts.at(i).trimmed().toDouble(&ok);
    if (!ok || !std::isfinite(v(i))) {
      throw UsageError(base::InvalidValue(optionName(option) + " value " + std::to_string(i + 1),
                                          "a finite number", base::quote(parts.at(i).toStdString()))
                           .what());
    }
  }
  return v;
}

/// nullopt after --help. @throws UsageError.
std::optional<RobotEvalOptions> parseRobot(const QStringList& args) {
  QCommandLineParser parser;
  const std::string description =
      "Evaluate one robot model at one state: M(q) q'' + F(q, q') = generalised forces, and\n"
      "q'' the (constrained) acceleration under the duties u, in the seed's coordinate order,\n"
      "signs and units (rad, m, s; u in [-1, 1]). For checking against an independent\n"
      "derivation.\n\n"
      "  rapid robot eval MODEL --params P.json --q v1,v2,... --qd v1,... --u v1,...\n"
      "                   [--contact NS|T|C|TC] [--config XY] [--json]\n\n"
      "--json prints {\"model\", \"q_names\", \"M\", \"F\", \"qdd\"}, and for models with clamp\n"
      "configurations \"lambda\", the constraint multipliers (N) in the seed's row order (the\n"
      "forces of the cable on the clamps, docs/skysweeper.md); the form issue 11 fixed, no\n"
      "schema keys (docs/cli-json.md). The parameter file gives exactly the model's symbols\n"
      "(robots/params/*.json are examples, with sources). A state off a holonomic constraint by\n"
      "more than 1e-9 is refused (exit 3).\n\nModels:\n" +
      modelList();
  parser.setApplicationDescription(QString::fromStdString(description));
  parser.addHelpOption();
  parser.addPositionalArgument("eval", "the action: eval");
  parser.addPositionalArgument("model", "the model, as listed above");
  const QCommandLineOption params_opt("params", "parameter file (rapid-robot-params JSON)", "FILE");
  const QCommandLineOption q_opt("q", "generalised coordinates, comma-separated", "LIST");
  const QCommandLineOption qd_opt("qd", "their rates, comma-separated", "LIST");
  const QCommandLineOption u_opt("u", "duties in [-1, 1], comma-separated", "LIST");
  const QCommandLineOption contact_opt(
      "contact", "stiction case (switchblade-perch): NS (default), T, C or TC", "CASE");
  const QCommandLineOption config_opt(
      "config", "clamp configuration (skysweeper): clamp 1 then clamp 2, each O, R or P", "XY");
  const QCommandLineOption json_opt("json", "print JSON");
  parser.addOptions({params_opt, q_opt, qd_opt, u_opt, contact_opt, config_opt, json_opt});
  if (!parseOrHelp(parser, args, "robot")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() != 2 || pos.constFirst() != "eval") throw UsageError("expected 'eval MODEL'");
  RobotEvalOptions o;
  o.model = robots::findEvalModel(pos.at(1).toStdString());
  if (o.model == nullptr) {
    std::string names;
    for (const auto& m : robots::evalModels()) {
      names += (names.empty() ? "" : ", ") + std::string(m.name);
    }
    throw UsageError("unknown model '" + pos.at(1).toStdString() + "': expected " + names);
  }
  for (const auto* option : {&params_opt, &q_opt, &qd_opt, &u_opt}) {
    if (!parser.isSet(*option)) throw UsageError(optionName(*option) + " is required");
  }
  const std::string q_names = joined(o.model->q_names, ", ");
  o.params_path = textValue(parser, params_opt);
  o.input.q = numberList(parser, q_opt, o.model->q_names.size(), q_names);
  o.input.qd = numberList(parser, qd_opt, o.model->q_names.size(), q_names);
  o.input.u = numberList(parser, u_opt, static_cast<std::size_t>(o.model->inputs), "duties");
  if (parser.isSet(contact_opt)) {
    if (!o.model->has_contact_cases) {
      throw UsageError("--contact: " + std::string(o.model->name) + " has no contact cases");
    }
    static constexpr std::string_view kCases[] = {"NS", "T", "C", "TC"};
    o.input.contact = choiceValue(parser, contact_opt, kCases);
  }
  if (o.model->has_configs) {
    if (!parser.isSet(config_opt)) {
      throw UsageError("--config XY is required for model '" + std::string(o.model->name) + "'");
    }
    o.input.config = textValue(parser, config_opt);
    try {
      (void)robots::parseClampConfig(o.input.config);
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--config: ") + e.what());
    }
  } else if (parser.isSet(config_opt)) {
    throw UsageError("--config: model '" + std::string(o.model->name) +
                     "' has no clamp configurations");
  }
  o.json = parser.isSet(json_opt);
  return o;
}

void evaluate(const RobotEvalOptions& o) {
  const robots::RobotParameterFile params = robots::readRobotParameterFile(o.params_path);
  // Unknown or missing symbols, a state off a constraint: the input, not the command line.
  const robots::EvalOutput out =
      readingInput([&] { return robots::evaluateModel(*o.model, params, o.input); });
  if (o.json) {
    Json j;  // the form issue 11 fixed: exactly these keys
    j["model"] = std::string(o.model->name);
    j["q_names"] = o.model->q_names;
    j["M"] = matrixJson(out.m);
    j["F"] = vectorJson(out.f);
    j["qdd"] = vectorJson(out.qdd);
    if (o.model->has_configs) j["lambda"] = vectorJson(out.lambda);
    printJson(j);
    return;
  }
  std::printf("model %s, q = (%s)\nM =\n", std::string(o.model->name).c_str(),
              joined(o.model->q_names, ", ").c_str());
  for (Eigen::Index i = 0; i < out.m.rows(); ++i) {
    for (Eigen::Index k = 0; k < out.m.cols(); ++k) std::printf(" %16.10g", out.m(i, k));
    std::printf("\n");
  }
  std::printf("F =");
  for (Eigen::Index i = 0; i < out.f.size(); ++i) std::printf(" %.10g", out.f(i));
  std::printf("\nqdd =");
  for (Eigen::Index i = 0; i < out.qdd.size(); ++i) std::printf(" %.10g", out.qdd(i));
  if (o.model->has_configs) {
    std::printf("\nlambda =");
    for (Eigen::Index i = 0; i < out.lambda.size(); ++i) std::printf(" %.10g", out.lambda(i));
  }
  std::printf("\n");
}

}  // namespace

void runRobot(const QStringList& args) {
  if (const auto options = parseRobot(args)) evaluate(*options);
}

}  // namespace rapid::app
