// Robot parameter files and the `rapid robot eval` model table: exact symbol sets, errors that
// name what was wrong, and evaluations against the models and printed forms.
#include "robots/robot_eval.h"
#include "base/numeric.h"
#include "tests/robots/test_params.h"

#include <gtest/gtest.h>

#include <cmath>

namespace rapid::robots {
namespace {

using base::kPi;

using test::robotParamsPath;

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(RobotParams, EveryCommittedNumberHasASourceAndTheModelsTakeExactlyTheirSymbols) {
  for (const char* f : {"mip-eyefling.json", "switchblade-v.json", "switchblade-c.json",
                        "switchblade-perch.json", "switchbot.json"}) {
    const RobotParameterFile file = readRobotParameterFile(robotParamsPath(f));
    for (const auto& [symbol, value] : file.values) {
      EXPECT_TRUE(file.sources.count(symbol) && !file.sources.at(symbol).empty())
          << f << ": " << symbol << " has no source";
    }
  }
  EXPECT_NO_THROW((void)switchbladeVParametersFrom(
      readRobotParameterFile(robotParamsPath("switchblade-v.json"))));
  EXPECT_NO_THROW(
      (void)switchbotParametersFrom(readRobotParameterFile(robotParamsPath("switchbot.json"))));
}

TEST(RobotParams, TheMipFileIsAppendixBsEyeFling) {
  const MipParameters f =
      mipParametersFrom(readRobotParameterFile(robotParamsPath("mip-eyefling.json")));
  const MipParameters p = eyeFlingParameters();
  EXPECT_NEAR(f.chassis_mass_kg, p.chassis_mass_kg, 1e-12);
  EXPECT_NEAR(f.wheel_radius_m, p.wheel_radius_m, 1e-12);
  EXPECT_NEAR(f.rotor_inertia_kgm2, p.rotor_inertia_kgm2, 1e-9);
  EXPECT_NEAR(f.motor.stall_torque_nm, p.motor.stall_torque_nm, 1e-5);
  EXPECT_NEAR(f.motor.backemf_damping_nm_s, p.motor.backemf_damping_nm_s, 1e-7);
}

TEST(RobotParams, ErrorsNameTheFileThePointerAndTheSymbol) {
  EXPECT_NE(errorOf([] {
              (void)parseRobotParameters("{\"parameters\": {\"m_C\": \"x\"}}", "p.json");
            }).find("p.json:1:24: /parameters/m_C: expected a finite number, got \"x\""),
            std::string::npos);
  EXPECT_NE(errorOf([] {
              (void)parseRobotParameters("{\"parametres\": {}}", "p.json");
            }).find("/parametres"),
            std::string::npos);
  EXPECT_NE(errorOf([] { (void)parseRobotParameters("{", "p.json"); }).find("p.json:1:"),
            std::string::npos);
  RobotParameterFile v = readRobotParameterFile(robotParamsPath("switchblade-v.json"));
  v.values["J_SM"] = 1e-3;
  EXPECT_NE(errorOf([&] { (void)switchbladeVParametersFrom(v); }).find("unknown parameter 'J_SM'"),
            std::string::npos);
  v.values.erase("J_SM");
  v.values.erase("L_T");
  EXPECT_NE(errorOf([&] { (void)switchbladeVParametersFrom(v); }).find("missing parameter 'L_T'"),
            std::string::npos);
}

TEST(RobotEval, EveryModelIsListedWithItsCoordinates) {
  ASSERT_NE(findEvalModel("switchbot7"), nullptr);
  EXPECT_EQ(findEvalModel("skysweeper-x"), nullptr);
  EXPECT_EQ(findEvalModel("switchblade-v")->q_names,
            (std::vector<std::string>{"x", "phi", "alpha", "theta"}));
  EXPECT_EQ(findEvalModel("switchbot4")->parameter_names.size(), 21u);
  EXPECT_EQ(findEvalModel("skysweeper")->q_names,
            (std::vector<std::string>{"x", "y", "theta", "gamma", "alpha"}));
  EXPECT_TRUE(findEvalModel("skysweeper")->has_configs);
  EXPECT_FALSE(findEvalModel("switchbot7")->has_configs);
  EXPECT_EQ(evalModels().size(), 6u);
}

TEST(RobotEval, MipMatchesTheModelsReducedDynamics) {
  const RobotParameterFile f = readRobotParameterFile(robotParamsPath("mip-eyefling.json"));
  EvalInput in{Eigen::Vector2d(0.3, 0.1), Eigen::Vector2d(-1.0, 0.5),
               Eigen::VectorXd::Constant(1, 0.2), "", ""};
  const EvalOutput out = evaluateModel(*findEvalModel("mip"), f, in);
  const MipModel model(mipParametersFrom(f));
  const Eigen::Vector4d xd = model.derivative(Eigen::Vector4d(0.3, 0.1, -1.0, 0.5), 0.2);
  EXPECT_NEAR(out.qdd(0), xd(2), 1e-10);
  EXPECT_NEAR(out.qdd(1), xd(3), 1e-10);
  EXPECT_LT((out.m - model.reduced().reducedMassMatrix(in.q)).norm(), 1e-12);
}

TEST(RobotEval, PerchingStictionCasesAndConstraintViolations) {
  const RobotParameterFile f = readRobotParameterFile(robotParamsPath("switchblade-perch.json"));
  const EvalModel& m = *findEvalModel("switchblade-perch");
  const SwitchbladePerchModel model(switchbladePerchParametersFrom(f));
  EvalInput in;
  in.q = model.fullPositions(Eigen::Vector3d(-1.5, kPi / 2, 1.4));
  in.qd = model.reduced().fullVelocities(Eigen::Vector3d(0.4, 0.4, 0.4));
  in.u = Eigen::Vector2d(0.1, -0.2);
  for (const char* c : {"T", "C", "TC", "NS"}) {
    in.contact = c;
    const EvalOutput out = evaluateModel(m, f, in);
    EXPECT_LT((out.m - out.m.transpose()).norm(), 1e-15);
    // The constrained motion keeps the no-slip rate and each stuck pair's rate at zero.
    EXPECT_NEAR(out.qdd(0) + f.values.at("r") * out.qdd(1) -
                    (f.values.at("r") + f.values.at("rho")) * out.qdd(2),
                0.0, 1e-10);
    const std::string cs = c;
    if (cs == "T" || cs == "TC") {
      EXPECT_NEAR(out.qdd(1), out.qdd(2), 1e-10);
    }
    if (cs == "C" || cs == "TC") {
      EXPECT_NEAR(out.qdd(2), out.qdd(3), 1e-10);
    }
  }
  in.contact = "TC";
  in.qd =
      model.reduced().fullVelocities(Eigen::Vector3d(0.5, 0.4, 0.4));  // treads slide: not stuck
  EXPECT_NE(errorOf([&] { (void)evaluateModel(m, f, in); }).find("stiction T needs"),
            std::string::npos);
  in.contact = "XY";
  EXPECT_NE(errorOf([&] { (void)evaluateModel(m, f, in); }).find("unknown stiction case"),
            std::string::npos);
  in.contact = "NS";
  in.q(0) += 1e-6;  // off the no-slip manifold
  EXPECT_NE(errorOf([&] { (void)evaluateModel(m, f, in); }).find("no-slip constraint"),
            std::string::npos);
  in.q(0) -= 1e-6;
  in.u = Eigen::VectorXd::Zero(3);
  EXPECT_NE(errorOf([&] { (void)evaluateModel(m, f, in); }).find("--u has 3 values, expected 2"),
            std::string::npos);
}

TEST(RobotEval, SevenDofRefusesAStateOffTheGround) {
  const RobotParameterFile f = readRobotParameterFile(robotParamsPath("switchbot.json"));
  const EvalModel& m = *findEvalModel("switchbot7");
  EvalInput in{Eigen::VectorXd::Zero(7), Eigen::VectorXd::Zero(7), Eigen::VectorXd::Zero(6), "",
               ""};
  const EvalOutput ok = evaluateModel(m, f, in);
  EXPECT_EQ(ok.m.rows(), 7);
  in.q(2) = 0.1;  // right knee bent alone: the left pulley leaves the ground
  EXPECT_NE(errorOf([&] { (void)evaluateModel(m, f, in); }).find("ground contact"),
            std::string::npos);
  in.q = Eigen::VectorXd::Zero(6);
  EXPECT_NE(errorOf([&] {
              (void)evaluateModel(m, f, in);
            }).find("--q has 6 values, expected 7 (phi_R, phi_L, alpha_R"),
            std::string::npos);
  in.q = Eigen::VectorXd::Zero(7);
  EXPECT_NE(errorOf([&] {
              EvalInput c = in;
              c.contact = "T";
              (void)evaluateModel(m, f, c);
            }).find("has no stiction cases"),
            std::string::npos);
}

}  // namespace
}  // namespace rapid::robots
