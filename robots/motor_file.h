#pragma once
// The motor parameter file (JSON, schema "rapid-motor-params" version 1): what `rapid export`
// writes and what the robot library, controller builds and the simulated bench read. This is the
// one reader/writer of that format in the project.
//
// Every torque-side quantity (k, J_E, b, c_M) refers to the shaft the dynamometer encoder
// measures: the gearbox OUTPUT, gear included. Motor-side equivalents (k/γ, J/γ², b/γ², c/γ)
// are derived, never stored as primary values.

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace rapid::robots {

/// An identified value with its standard error (absent for catalogue values).
struct Estimate {
  double value = 0.0;
  std::optional<double> se;
};

struct MotorParameters {
  std::string model;                   ///< e.g. "Maxon A-max 22 64:1"
  std::string serial;                  ///< empty for a lot average or a catalogue entry
  std::string lot;                     ///< empty unless exported from a lot
  std::optional<double> gear_ratio;    ///< γ, output turns per motor turn inverse (64 for 64:1)
  double supply_v = 0.0;               ///< supply voltage the derived σ is meant for (V)
  Estimate r_ohm;                      ///< armature + driver resistance (Ω)
  Estimate k_nm_per_a;                 ///< torque/back-EMF constant at the output shaft (N·m/A)
  Estimate je_kgm2;                    ///< effective motor+gearbox inertia at the output (kg·m²)
  Estimate b_nm_s;                     ///< viscous friction at the output (N·m·s)
  Estimate cm_nm;                      ///< Coulomb friction at the output (N·m)
  std::optional<double> inductance_h;  ///< optional; used only by simulations
  std::optional<double> stiction_nm;   ///< optional breakaway torque; simulations only
  nlohmann::json provenance = nlohmann::json::object();  ///< trials, lot, rig, version, date

  /// Stall torque σ = k·V_S/r at supply_v (eq. 2.8), output side (N·m).
  [[nodiscard]] double stallTorqueNm() const;
  /// Back-EMF damping ζ = k²/r (eq. 2.8), output side (N·m·s).
  [[nodiscard]] double backEmfDampingNmS() const;
};

/// Parses a motor parameter file. @throws base::InputError naming `source`, the line:column and
/// JSON pointer of the offending field and what was expected (e.g. "motor.json:7:16:
/// /k_nm_per_a/value: expected a finite number > 0, got -0.3").
MotorParameters parseMotorParameters(std::string_view json_text, std::string_view source);
/// @throws base::FileError (unreadable), base::InputError (malformed).
MotorParameters readMotorFile(const std::filesystem::path& path);

/// Writes the file with units and reference side stated, derived σ and ζ, and the motor-side
/// equivalents when a gear ratio is known.
std::string formatMotorParameters(const MotorParameters& motor);
/// base::writeFileAtomically. @throws base::FileError.
void writeMotorFile(const std::filesystem::path& path, const MotorParameters& motor);

}  // namespace rapid::robots
