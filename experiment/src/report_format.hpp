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

/// The paper's value of table / task / method in a report's "paper" object, else nullptr.
inline const nlohmann::json* report_paper_value(const nlohmann::json& paper, const char* table,
                                                const std::string& task,
                                                const std::string& method) {
  if (!paper.is_object() || !paper.contains(table) || !paper[table].contains(task) ||
      !paper[table][task].contains(method))
    return nullptr;
  return &paper[table][task][method];
}

/// The revisions a report's cells were computed at, comma-separated (else the report's own).
inline std::string report_revisions_text(const nlohmann::json& report) {
  std::string text;
  for (const auto& r : report.value("revisions", nlohmann::json::array()))
    text += (text.empty() ? "" : ", ") + r.get<std::string>();
  if (text.empty())
    text = report.value("provenance", nlohmann::json::object())
               .value("git_revision", std::string("?"));
  return text;
}

}  // namespace ds::report_format
