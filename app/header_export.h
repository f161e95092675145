#pragma once
// Export of identified motor parameters: aggregation of stored identifications into one
// robots::MotorParameters (written by robots/motor_file.h, the one JSON writer), and the C header
// for controller firmware.
//
// Reference side: k, J_E, b, c_M are identified at the shaft the encoder measures, the gearbox
// OUTPUT (gear included). Motor-side equivalents (k/γ, J/γ², b/γ², c/γ) are added when γ is known.

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "robots/motor_file.h"
#include "store/store.h"

namespace rapid::app {

/// The stored results cannot support the export (e.g. no rig calibration, so no J_E, c_M).
class ExportRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ExportSelection {
  std::string what;  ///< "motor M1", "lot L", "result 12": for messages and provenance
  std::string lot;   ///< set for a lot export
  std::vector<store::ResultRow> results;
  std::vector<store::RigRow> rigs;  ///< the calibrations the results used
};

/// One parameter set from the selected identifications.
///   one result:  its values and standard errors;
///   N > 1:       the mean over the results, se = sample std / sqrt(N) (standard error of the mean
///                over independent trials; the per-fit standard errors are smaller and ignored).
/// Only results identified with a rig calibration count (J_E, c_M need one, eqs. 2.9, 2.11);
/// the others are listed in provenance as excluded. `supply_v` overrides the trials' nominal
/// supply. Throws ExportRefused when no result has J_E/c_M, when the results mix motor models,
/// or when no supply voltage is known.
robots::MotorParameters aggregateMotorParameters(const ExportSelection& selection,
                                                 std::optional<double> supply_v);

struct HeaderOptions {
  std::string prefix = "RAPID_MOTOR";  ///< macro prefix; the include guard is <prefix>_H
};

/// A C99/C++ header: one #define per constant with its unit in the name, an include guard and
/// the provenance in a comment. Throws std::invalid_argument for a prefix that is not a C
/// identifier.
std::string formatMotorHeader(const robots::MotorParameters& motor, const HeaderOptions& options);

}  // namespace rapid::app
