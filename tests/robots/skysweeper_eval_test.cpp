// `rapid robot eval skysweeper`: the model table entry against the SkySweeper model and an
// independent Udwadia-Kalaba solve on the engine's declaration, its refusals, and the real binary.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "base/numeric.h"
#include "robots/robot_eval.h"
#include "tests/app/rapid_process.h"
#include "tests/temp_dir.h"

namespace rapid::robots {
namespace {

using base::kPi;
using rapid::testing::TempDir;

std::string paramsPath() {
  return std::string(RAPID_SOURCE_DIR) + "/robots/params/skysweeper.json";
}

const EvalModel& skysweeper() {
  const EvalModel* m = findEvalModel("skysweeper");
  EXPECT_NE(m, nullptr);
  return *m;
}

EvalInput prState() {
  EvalInput in;
  in.config = "PR";
  in.q.resize(5);
  in.q << 0.1, 0.0, 0.8, 0.3, kPi - 0.8;  // a V, both clamps on the cable
  in.qd.resize(5);
  in.qd << 0.0, 0.0, 0.7, -0.4, -0.7;  // clamp 2 rolls: 2L(sin θ θ̇ + sin α α̇) = 0
  in.u = Eigen::VectorXd::Constant(1, 0.4);
  return in;
}

TEST(SkySweeperEval, MatchesTheModelAndUdwadiaKalaba) {
  const RobotParameterFile file = readRobotParameterFile(paramsPath());
  const EvalInput in = prState();
  const EvalOutput out = evaluateModel(skysweeper(), file, in);
  const SkySweeperModel model(skySweeperParametersFrom(file));
  EXPECT_LT((out.m - model.massMatrix(in.q)).norm(), 1e-15);
  EXPECT_LT((out.f - model.biasForces(in.q, in.qd)).norm(), 1e-15);
  ASSERT_EQ(out.lambda.size(), 3);  // y₁, x₁, y₂
  // Independent: the engine's M and F, the rows differentiated twice, eq. 2.61.
  const LagrangianSystem engine = model.engineSystem();
  const ClampConfig c = parseClampConfig("PR");
  AccelerationConstraint uk;
  uk.evaluate = [&](const VectorView& q, const VectorView& qd, DofMatrix& a, DofVector& b) {
    a = model.constraintMatrix(c, q);
    b = -model.constraintRateTimesQd(c, q, qd);
  };
  const Eigen::VectorXd qdd = udwadiaKalabaAccelerations(engine, uk, in.q, in.qd, in.u);
  EXPECT_LT((out.qdd - qdd).norm(), 1e-10 * (1.0 + qdd.norm()));
  // λ from M q̈ + F − Bτ = Aᵀλ.
  const Eigen::MatrixXd a = model.constraintMatrix(c, in.q);
  const Eigen::VectorXd residual =
      out.m * out.qdd + out.f -
      SkySweeperModel::inputMatrix() * model.motorTorque({0.4, false}, in.qd) -
      a.transpose() * out.lambda;
  EXPECT_LT(residual.norm(), 1e-10);
}

TEST(SkySweeperEval, HangingAtRestTheClampCarriesTheWeight) {
  const RobotParameterFile file = readRobotParameterFile(paramsPath());
  EvalInput in;
  in.config = "RO";
  in.q = Eigen::VectorXd::Zero(5);
  in.qd = Eigen::VectorXd::Zero(5);
  in.u = Eigen::VectorXd::Zero(1);
  const EvalOutput out = evaluateModel(skysweeper(), file, in);
  ASSERT_EQ(out.lambda.size(), 1);
  EXPECT_NEAR(out.lambda(0), 2.0 * 0.233 * 9.81, 1e-12);
  EXPECT_LT(out.qdd.norm(), 1e-12);
}

TEST(SkySweeperEval, RefusesWhatIsWrongByName) {
  const RobotParameterFile file = readRobotParameterFile(paramsPath());
  EvalInput in = prState();
  in.config = "";
  EXPECT_THROW(evaluateModel(skysweeper(), file, in), std::invalid_argument);
  in.config = "PX";
  EXPECT_THROW(evaluateModel(skysweeper(), file, in), std::invalid_argument);
  in = prState();
  in.q(4) += 0.01;  // clamp 2 off the cable
  try {
    (void)evaluateModel(skysweeper(), file, in);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("clamp 2 on the cable"), std::string::npos) << e.what();
  }
  in = prState();
  in.qd(0) = 0.2;  // the pivot moving
  EXPECT_THROW(evaluateModel(skysweeper(), file, in), std::invalid_argument);
  EvalInput mip;
  mip.q = Eigen::Vector2d(0.0, 0.1);
  mip.qd = Eigen::Vector2d::Zero();
  mip.u = Eigen::VectorXd::Zero(1);
  mip.config = "PR";
  EXPECT_THROW(evaluateModel(*findEvalModel("mip"),
                             readRobotParameterFile(std::string(RAPID_SOURCE_DIR) +
                                                    "/robots/params/mip-eyefling.json"),
                             mip),
               std::invalid_argument);
}

TEST(SkySweeperEval, TheBinaryPrintsLambdaAndMapsErrorsToExitCodes) {
  namespace fs = std::filesystem;
  const TempDir scratch("sky-eval");
  const fs::path& dir = scratch.path();
  const std::vector<std::string> base{
      "robot",           "eval", "skysweeper", "--params", paramsPath(), "--q",
      "0,0,0.3,0.1,0.2", "--qd", "0,0,1,0,-1", "--u",      "0.5"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> a = base;
    a.insert(a.end(), extra.begin(), extra.end());
    return rapid::testing::runRapid(a, dir);
  };
  const auto ok = with({"--config", "PO", "--json"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const auto j = nlohmann::json::parse(ok.out);
  EXPECT_EQ(j["model"], "skysweeper");
  EXPECT_EQ(j["q_names"].size(), 5u);
  EXPECT_EQ(j["lambda"].size(), 2u);
  EXPECT_EQ(j["M"].size(), 5u);
  EXPECT_EQ(with({}).exit_code, 2);                   // --config missing
  EXPECT_EQ(with({"--config", "PRX"}).exit_code, 2);  // not two letters
  EXPECT_EQ(with({"--config", "PR"}).exit_code, 3);   // clamp 2 is not on the cable
}

}  // namespace
}  // namespace rapid::robots
