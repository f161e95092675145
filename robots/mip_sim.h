#pragma once
// Closed-loop simulation of the MIP (section 3.1 controller on the section 2.3 plant): the
// nonlinear continuous plant integrated with fixed-step RK4 or adaptive Dormand-Prince 5(4)
// (Boost.Odeint), the discrete controller at 1/h with zero-order hold, sensor models (encoder
// quantisation; gyro and accelerometer with white noise and bias) and the complementary filter of
// section 4.1 as the estimator.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Dense>

#include "robots/mip.h"
#include "robots/sensors.h"

namespace rapid::robots {

enum class MipScenario { kTilt, kPush, kDrive };
enum class Integrator { kRk4, kDopri5 };

/// "tilt" | "push" | "drive"; @throws std::invalid_argument listing the valid names.
MipScenario parseMipScenario(std::string_view name);
Integrator parseIntegrator(std::string_view name);
const char* scenarioName(MipScenario s);

/// The MIP's sensors (section 4.4 models of robots/sensors.h); the wheel encoder's resolution is
/// MipParameters::encoder_counts_per_rev.
struct MipSensorModel {
  /// White noise 0.005 rad/s per sample; 0.002 rad/s residual bias after start-up calibration.
  GyroModel gyro{0.005, 0.002};
  /// 0.05 m/s² per axis per sample; 0.02 m/s² bias on the chassis forward axis (axis 0).
  AccelerometerModel accel{0.05, Eigen::Vector2d(0.02, 0.0)};
  double accel_height_m = 0.05;  ///< sensor position along the chassis from the axle
};

struct MipSimOptions {
  MipScenario scenario = MipScenario::kTilt;
  double duration_s = 5.0;
  double initial_tilt_rad = 10.0 * 3.14159265358979323846 / 180.0;  ///< tilt scenario
  double push_force_n = 3.0;  ///< horizontal force on the chassis centre of mass
  /// The push acts over the control periods whose midpoint lies in [start, start + duration)
  /// (held like the duty: exact when both are multiples of the control period, as by default).
  double push_start_s = 1.0;
  double push_duration_s = 0.1;
  double drive_distance_m = 0.5;  ///< drive scenario: target axle position
  double drive_ramp_s = 2.0;      ///< reference ramps over this time from t = 0.5 s
  Integrator integrator = Integrator::kRk4;
  double rk4_step_s = 1e-3;  ///< 1 kHz
  double dopri_abs_tol = 1e-9;
  double dopri_rel_tol = 1e-9;
  bool integral_action = true;  ///< use K_i (u = K_i(x̃, ξ)) rather than K
  bool ideal_sensors = false;   ///< feed back the true state (no sensors, no estimator)
  bool plant_coulomb = true;    ///< include the motors' Coulomb friction in the plant
  std::uint32_t seed = 1;
  MipSensorModel sensors;
  double crossover_rad_s = 0.5;    ///< complementary filter ω_c (section 4.1)
  double gyro_lowpass_rad_s = 60;  ///< θ̇ low-pass (section 4.1)
  double fall_angle_rad = 1.2;     ///< |θ| beyond this counts as a fall; the run stops

  /// @throws std::invalid_argument naming the field.
  void validate() const;
};

struct MipSample {
  double t_s = 0.0;
  Eigen::Vector4d x = Eigen::Vector4d::Zero();      ///< true (φ, θ, φ̇, θ̇)
  Eigen::Vector4d x_est = Eigen::Vector4d::Zero();  ///< estimated
  double reference_phi_rad = 0.0;
  double u = 0.0;  ///< duty applied over [t, t + h)
  double push_n = 0.0;
};

struct MipSimResult {
  std::vector<MipSample> samples;  ///< one per control period
  bool fell = false;
  double max_tilt_rad = 0.0;
  double settling_time_s = 0.0;   ///< last time |θ| > 1°
  double final_position_m = 0.0;  ///< axle x = −rφ at the end
  double position_error_m = 0.0;  ///< final x minus the scenario's target
  double rms_duty = 0.0;
  double max_abs_duty = 0.0;
  long integrator_steps = 0;
  double wheel_radius_m = 0.0;
  double chassis_com_m = 0.0;
};

/// Runs the scenario: `plant` is integrated, `controller` (designed on any model) closes the
/// loop. The result is the trajectory and its figures; presenting it (CSV, animation) is the
/// application's (app/mip_sim_output.h). @throws std::invalid_argument for bad options.
MipSimResult simulateMip(const MipModel& plant, const MipController& controller,
                         const MipSimOptions& options);

}  // namespace rapid::robots
