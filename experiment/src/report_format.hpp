// Internal: number formatting shared by the report's statistics and its renderer.
#pragma once

#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

namespace ds::report_format {

/// v with printf format f; "—" when v is not finite.
inline std::string fmt(double v, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "—";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}
/// "v ± half" (half with 2 significant digits); v alone when half is not finite.
inline std::string pm(double v, double half, const char* f = "%.4g") {
  if (!std::isfinite(v)) return "—";
  if (!std::isfinite(half)) return fmt(v, f);
  return fmt(v, f) + " ± " + fmt(half, "%.2g");
}
/// A CSV field: 10 significant digits, empty when not finite.
inline std::string csv_num(double v) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}
/// A JSON number, null when not finite.
inline nlohmann::json jnum(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}
/// j[key] as a number: NaN when missing or null (JSON has no NaN).
inline double num(const nlohmann::json& j, const char* key) {
  if (!j.is_object()) return std::numeric_limits<double>::quiet_NaN();
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>()
                                          : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace ds::report_format
