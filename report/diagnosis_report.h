// The presentation of a diagnosis: the JSON contract of
// docs/diagnose.md and one self-contained HTML page, made from the DiagnoseResult that
// estimation/diagnose computes. A library of its own (report/): the estimation
// library computes and never formats.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "config/status.h"
#include "estimation/diagnose/diagnose.h"

namespace blurmatch::estimation::diagnose {

// {"model", "noise", "noise_sigma_dn", "chi2_dof", "rms_dn", "params", "candidates",
//  "verdict", "frames"} exactly as the issue specifies, plus "ladder", "structure",
//  "worst_edges" and "thresholds".
nlohmann::ordered_json toJson(const DiagnoseResult& result);

// The report page: residual images, the worst profiles against the model,
// width against angle, l measured against predicted (--motion exposure), the
// candidates table and the error ladder, inline SVG only (no network, no script).
std::string htmlReport(const DiagnoseResult& result, const std::string& title);

// Writes DIR/index.html (creating DIR). IoError naming the file on failure.
Status writeHtmlReport(const DiagnoseResult& result, const std::filesystem::path& dir, const std::string& title);

}  // namespace blurmatch::estimation::diagnose
