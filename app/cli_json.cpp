#include "app/cli_json.h"

#include <cmath>
#include <cstdio>
#include <string>

namespace rapid::app {

Json jsonDocument(std::string_view name) {
  Json j = Json::object();
  j["schema"] = "rapid-" + std::string(name);
  j["schema_version"] = kCliJsonVersion;
  return j;
}

void putEstimate(Json& j, std::string_view key, const ident::ParameterEstimate& e) {
  const std::string k(key);
  j[k] = numberOrNull(e.value);
  // An estimate that is not a number (not identified) has no standard error either.
  j[k + "_se"] = std::isfinite(e.value) ? numberOrNull(e.se) : Json(nullptr);
}

void putEstimate(Json& j, std::string_view key, const std::optional<ident::ParameterEstimate>& e) {
  if (e) {
    putEstimate(j, key, *e);
    return;
  }
  const std::string k(key);
  j[k] = nullptr;
  j[k + "_se"] = nullptr;
}

Json numberOrNull(std::optional<double> v) {
  if (!v || !std::isfinite(*v)) return nullptr;
  return *v;
}

void printJson(const Json& j) {
  std::printf("%s\n", j.dump(2).c_str());
}

}  // namespace rapid::app
