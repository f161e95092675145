// rapid robot eval: one model (robots/robot_eval.h) at one state, for checking against an
// independent derivation. Models plug in by an entry of robots::evalModels().

#include <QCommandLineParser>

#include <cstdio>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "app/cli.h"
#include "app/robot_output.h"
#include "robots/robot_eval.h"

namespace rapid::app {

namespace {

std::string modelList() {
  std::string s;
  for (const auto& m : robots::evalModels()) {
    std::string q, p;
    for (const auto& n : m.q_names) q += (q.empty() ? "" : ", ") + n;
    for (const auto& n : m.parameter_names) p += (p.empty() ? "" : " ") + n;
    s += "  " + std::string(m.name) + ": " + std::string(m.summary) + "\n    q = (" + q + "), " +
         std::to_string(m.inputs) + " input(s)" +
         (m.has_contact_cases ? ", --contact NS|T|C|TC" : "") +
         (m.has_configs ? ", --config XY (lambda in the JSON)" : "") + "\n    parameters: " + p +
         "\n";
  }
  return s;
}

struct Failure {
  int code;
  std::string message;
};

Eigen::VectorXd parseList(const QString& text, const char* option) {
  const QStringList parts = text.split(',', Qt::KeepEmptyParts);
  Eigen::VectorXd v(parts.size());
  for (int i = 0; i < parts.size(); ++i) {
    bool ok = false;
    v(i) = parts.at(i).trimmed().toDouble(&ok);
    if (!ok || !std::isfinite(v(i))) {
      throw Failure{kExitUsage, std::string(option) + ": value " + std::to_string(i + 1) + " '" +
                                    parts.at(i).toStdString() + "' is not a number"};
    }
  }
  return v;
}

}  // namespace

int runRobot(const QStringList& args) {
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
      "forces of the cable on the clamps, docs/skysweeper.md). The parameter file gives\n"
      "exactly the model's symbols (robots/params/*.json are examples, with sources). A state\n"
      "off a holonomic constraint by more than 1e-9 is refused (exit 3).\n\nModels:\n" +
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
  if (const auto done = parseArguments(parser, args, "robot")) return *done;
  try {
    const QStringList pos = parser.positionalArguments();
    if (pos.size() != 2 || pos.at(0) != "eval") {
      throw Failure{kExitUsage, "expected 'eval MODEL'"};
    }
    const robots::EvalModel* model = robots::findEvalModel(pos.at(1).toStdString());
    if (model == nullptr) {
      std::string names;
      for (const auto& m : robots::evalModels())
        names += (names.empty() ? "" : ", ") + std::string(m.name);
      throw Failure{kExitUsage,
                    "unknown model '" + pos.at(1).toStdString() + "': expected " + names};
    }
    for (const auto* o : {&params_opt, &q_opt, &qd_opt, &u_opt}) {
      if (!parser.isSet(*o))
        throw Failure{kExitUsage, "--" + o->names().front().toStdString() + " is required"};
    }
    robots::EvalInput in;
    in.q = parseList(parser.value(q_opt), "--q");
    in.qd = parseList(parser.value(qd_opt), "--qd");
    in.u = parseList(parser.value(u_opt), "--u");
    in.contact = parser.value(contact_opt).toStdString();
    if (!in.contact.empty() && in.contact != "NS" && in.contact != "T" && in.contact != "C" &&
        in.contact != "TC") {
      throw Failure{kExitUsage, "--contact '" + in.contact + "': expected NS, T, C or TC"};
    }
    in.config = parser.value(config_opt).toStdString();
    if (model->has_configs) {
      if (in.config.empty()) {
        throw Failure{kExitUsage,
                      "--config XY is required for model '" + std::string(model->name) + "'"};
      }
      try {
        (void)robots::parseClampConfig(in.config);
      } catch (const std::invalid_argument& e) {
        throw Failure{kExitUsage, std::string("--config: ") + e.what()};
      }
    } else if (!in.config.empty()) {
      throw Failure{kExitUsage, "--config: model '" + std::string(model->name) +
                                    "' has no clamp configurations"};
    }
    robots::RobotParameterFile params;
    try {
      params = robots::readRobotParameterFile(parser.value(params_opt).toStdString());
    } catch (const std::exception& e) {
      throw Failure{kExitInvalidInput, e.what()};
    }
    robots::EvalOutput out;
    try {
      // Counts and --contact first (usage), then parameters and the state (input).
      robots::EvalInput shape = in;
      if (static_cast<std::size_t>(in.q.size()) != model->q_names.size() ||
          static_cast<std::size_t>(in.qd.size()) != model->q_names.size() ||
          in.u.size() != model->inputs || (!in.contact.empty() && !model->has_contact_cases)) {
        try {
          (void)robots::evaluateModel(*model, params, shape);
        } catch (const std::invalid_argument& e) {
          throw Failure{kExitUsage, e.what()};
        }
      }
      out = robots::evaluateModel(*model, params, in);
    } catch (const std::invalid_argument& e) {
      throw Failure{kExitInvalidInput, e.what()};
    }
    if (parser.isSet(json_opt)) {
      nlohmann::ordered_json j;
      j["model"] = std::string(model->name);
      j["q_names"] = model->q_names;
      j["M"] = matrixJson(out.m);
      j["F"] = vectorJson(out.f);
      j["qdd"] = vectorJson(out.qdd);
      if (model->has_configs) j["lambda"] = vectorJson(out.lambda);
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("model %s, q = (", std::string(model->name).c_str());
      for (std::size_t i = 0; i < model->q_names.size(); ++i) {
        std::printf("%s%s", i ? ", " : "", model->q_names[i].c_str());
      }
      std::printf(")\nM =\n");
      for (Eigen::Index i = 0; i < out.m.rows(); ++i) {
        for (Eigen::Index k = 0; k < out.m.cols(); ++k) std::printf(" %16.10g", out.m(i, k));
        std::printf("\n");
      }
      std::printf("F =");
      for (Eigen::Index i = 0; i < out.f.size(); ++i) std::printf(" %.10g", out.f(i));
      std::printf("\nqdd =");
      for (Eigen::Index i = 0; i < out.qdd.size(); ++i) std::printf(" %.10g", out.qdd(i));
      if (model->has_configs) {
        std::printf("\nlambda =");
        for (Eigen::Index i = 0; i < out.lambda.size(); ++i) std::printf(" %.10g", out.lambda(i));
      }
      std::printf("\n");
    }
  } catch (const Failure& f) {
    std::fprintf(stderr, "rapid robot: %s\n", f.message.c_str());
    if (f.code == kExitUsage) std::fprintf(stderr, "\n%s", qPrintable(helpText(parser, "robot")));
    return f.code;
  }
  return kExitOk;
}

}  // namespace rapid::app
