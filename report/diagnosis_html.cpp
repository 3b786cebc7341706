#include <algorithm>
#include <cmath>
#include <sstream>

#include "config/files.h"
#include "config/validators.h"
#include "report/diagnosis_report.h"

namespace blurmatch::estimation::diagnose {
namespace {

// Text for HTML: markup characters as entities, and control characters and
// escape sequences (a file's content: a path, a message) shown as \xNN, as on
// the terminal (config/validators.h), never passed through.
std::string esc(const std::string& text) {
  const std::string s = validators::escapeForTerminal(text);
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else if (c == '\'') o += "&#39;";
    else o += c;
  }
  return o;
}

std::string fmt(double v, int prec = 4) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream s;
  s.precision(prec);
  s << v;
  return s.str();
}

// A scatter/line plot in SVG: series of points (x, y); lines when `line`.
struct Series {
  std::vector<std::pair<double, double>> pts;
  std::string colour;
  bool line = false;
  std::string label;
  bool markers = false;  // a line's points marked too (a line of one point draws nothing)
};

std::string plot(const std::vector<Series>& series, const std::string& xLabel, const std::string& yLabel,
                 int w = 420, int h = 260) {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const auto& s : series)
    for (const auto& [x, y] : s.pts)
      if (std::isfinite(x) && std::isfinite(y)) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y),
                                                y1 = std::max(y1, y);
  if (x0 > x1) return "<p>(no data)</p>";
  // A degenerate range (one point, or all equal) is widened around its value, which then sits mid-plot.
  auto widen = [](double& lo, double& hi) {
    if (hi - lo >= 1e-9) return;
    const double half = std::max(0.5, 0.1 * std::abs(lo));
    const double mid = 0.5 * (lo + hi);
    lo = mid - half, hi = mid + half;
  };
  widen(x0, x1);
  widen(y0, y1);
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad, y1 += pad;
  const int ml = 50, mb = 34, mt = 10, mr = 10;
  auto X = [&](double x) { return ml + (x - x0) / (x1 - x0) * (w - ml - mr); };
  auto Y = [&](double y) { return h - mb - (y - y0) / (y1 - y0) * (h - mb - mt); };
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h << "' class='plot'>";
  o << "<rect x='" << ml << "' y='" << mt << "' width='" << w - ml - mr << "' height='" << h - mb - mt
    << "' fill='#fafafa' stroke='#999'/>";
  for (int k = 0; k <= 4; ++k) {
    const double xv = x0 + (x1 - x0) * k / 4, yv = y0 + (y1 - y0) * k / 4;
    o << "<text x='" << X(xv) << "' y='" << h - mb + 14 << "' font-size='10' text-anchor='middle'>" << fmt(xv, 3)
      << "</text>";
    o << "<text x='" << ml - 4 << "' y='" << Y(yv) + 3 << "' font-size='10' text-anchor='end'>" << fmt(yv, 3)
      << "</text>";
  }
  o << "<text x='" << (ml + w - mr) / 2 << "' y='" << h - 4 << "' font-size='11' text-anchor='middle'>" << esc(xLabel)
    << "</text>";
  o << "<text x='12' y='" << (mt + h - mb) / 2 << "' font-size='11' text-anchor='middle' transform='rotate(-90 12 "
    << (mt + h - mb) / 2 << ")'>" << esc(yLabel) << "</text>";
  int legend = 0;
  for (const auto& s : series) {
    if (s.line) {
      o << "<polyline fill='none' stroke='" << s.colour << "' stroke-width='1.5' points='";
      for (const auto& [x, y] : s.pts)
        if (std::isfinite(x) && std::isfinite(y)) o << X(x) << "," << Y(y) << " ";
      o << "'/>";
    }
    if (!s.line || s.markers) {  // a scatter's dots, or a line's markers (larger)
      const char* radius = s.line ? "3" : "1.6";
      for (const auto& [x, y] : s.pts)
        if (std::isfinite(x) && std::isfinite(y))
          o << "<circle cx='" << X(x) << "' cy='" << Y(y) << "' r='" << radius << "' fill='" << s.colour << "'/>";
    }
    if (!s.label.empty())
      o << "<text x='" << ml + 6 << "' y='" << mt + 12 + 12 * legend++ << "' font-size='10' fill='" << s.colour
        << "'>" << esc(s.label) << "</text>";
  }
  o << "</svg>";
  return o.str();
}

std::string residualImage(const ResidualImage& img) {
  if (img.width == 0) return "";
  const int scale = std::max(1, 300 / std::max(img.width, img.height));
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << img.width * scale << "' height='" << img.height * scale
    << "' viewBox='0 0 " << img.width << " " << img.height << "' shape-rendering='crispEdges' class='residual'>";
  o << "<rect width='" << img.width << "' height='" << img.height << "' fill='#ddd'/>";
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const float z = img.z[static_cast<size_t>(y) * img.width + x];
      if (std::isnan(z)) continue;
      const double t = std::clamp(z / 4.0, -1.0, 1.0);
      const int r = t > 0 ? 255 : static_cast<int>(255 * (1 + t)), b = t < 0 ? 255 : static_cast<int>(255 * (1 - t));
      const int g = static_cast<int>(255 * (1 - std::abs(t)));
      o << "<rect x='" << x << "' y='" << y << "' width='1' height='1' fill='rgb(" << r << "," << g << "," << b
        << ")'/>";
    }
  o << "</svg>";
  return o.str();
}

}  // namespace

std::string htmlReport(const DiagnoseResult& r, const std::string& title) {
  std::ostringstream o;
  o << "<!DOCTYPE html><html><head><meta charset='utf-8'><title>" << esc(title) << "</title><style>"
    << "body{font-family:sans-serif;margin:20px;max-width:1300px}table{border-collapse:collapse;margin:8px 0}"
    << "td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px;text-align:right}th{background:#eee}"
    << ".fig{display:inline-block;margin:6px;vertical-align:top}.fig p{margin:2px;font-size:12px}"
    << "#verdict{font-size:20px;padding:10px;background:#eef;border:1px solid #99c}</style></head><body>";
  o << "<h1>blurmatch diagnose: " << esc(title) << "</h1>";
  o << "<div id='verdict'>Verdict: missing effect <b id='missing-effect'>"
    << esc(r.verdict.missingEffect ? *r.verdict.missingEffect : std::string("none")) << "</b>; unexplained: <b id='unexplained'>"
    << (r.verdict.unexplained ? "yes" : "no") << "</b><br><small>" << esc(r.verdict.reason) << "</small></div>";
  o << "<h2>Model</h2><p>" ;
  for (const auto& m : r.model) o << esc(m) << " ";
  o << "</p><p>noise: read " << fmt(r.noise.readDn) << " DN, shot " << fmt(r.noise.shotDn2PerDn)
    << " DN^2/DN (sigma at mid-grey " << fmt(r.noiseSigmaMidDn) << " DN, from " << r.noise.samples
    << " plateau pairs)";
  if (r.noiseLinear)
    o << "; through the fitted response, in the linear signal: read " << fmt(r.noiseLinear->readDn) << " DN, shot "
      << fmt(r.noiseLinear->shotDn2PerDn) << " DN^2/DN";
  o << "; chi2/dof <b>" << fmt(r.fit.chi2Dof) << "</b>, rms " << fmt(r.fit.rmsDn) << " DN over "
    << r.fit.residualCount << " pixels, " << r.fit.parameterCount << " parameters</p>";
  o << "<table><tr><th>effect</th><th>parameter</th><th>value</th><th>sigma</th></tr>";
  for (const auto& [e, rows] : r.params)
    for (const auto& [n, v, s] : rows)
      o << "<tr><td>" << esc(e) << "</td><td>" << esc(n) << "</td><td>" << fmt(v, 6) << "</td><td>" << fmt(s, 3)
        << "</td></tr>";
  o << "</table><p><small>per-frame parameters: medians over the frames</small></p>";

  o << "<h2>Error ladder</h2>";
  {
    std::vector<Series> s(1);
    s[0].colour = "#c33";
    s[0].line = true;
    s[0].markers = true;
    o << "<table><tr><th>step</th><th>chi2/dof</th></tr>";
    for (size_t k = 0; k < r.ladder.size(); ++k) {
      o << "<tr><td style='text-align:left'>" << esc(r.ladder[k].label) << "</td><td>" << fmt(r.ladder[k].chi2Dof)
        << "</td></tr>";
      s[0].pts.push_back({double(k), r.ladder[k].chi2Dof});
    }
    o << "</table>" << plot(s, "step (see table)", "chi2/dof");
  }
  o << "<h2>Candidates</h2>";
  if (!r.candidates.empty() && static_cast<size_t>(r.candidateFrames) < r.fit.residualsDn.size())
    o << "<p>Each refit and compared on " << r.candidateFrames << " of " << r.fit.residualsDn.size()
      << " frames spread over the session (the model's chi2/dof there " << fmt(r.candidateBaseChi2Dof) << ").</p>";
  o << "<p>Each candidate is first screened with a short refit, and the best ones go on in rounds (a refit can "
       "only lower its chi2, so a screened delta BIC is an upper bound); the best one is refit to convergence. "
       "The last column gives each candidate's iterations.</p>";
  o << "<table><tr><th>effect</th><th>delta BIC</th><th>chi2/dof after</th><th>excess removed</th>"
    << "<th>parameters</th><th>refit</th></tr>";
  for (const auto& c : r.candidates) {
    o << "<tr><td style='text-align:left'>" << esc(c.effect) << "</td><td>" << fmt(c.deltaBic, 6) << "</td><td>"
      << fmt(c.chi2DofAfter) << "</td><td>" << esc(excessRemovedCell(c, r.candidateBaseChi2Dof, r.candidateBaseDof, noiseSamplesOf(r)))
      << "</td><td style='text-align:left'>";
    for (size_t k = 0; k < c.paramNames.size(); ++k)
      o << esc(c.paramNames[k]) << " = " << fmt(c.values[k], 5) << " &plusmn; " << fmt(c.sigmas[k], 2) << " ";
    o << "</td><td>" << c.iterations << " iterations"
      << (c.converged ? "" : c.screened ? ", screened" : ", stopped at the cap") << "</td></tr>";
  }
  o << "</table>";
  const auto& sc = r.analysis.scores;
  // Each score beside what the candidates say of the effect it suggests, so
  // that a high score the fits reject reads as what it is: structure the
  // suggested effect does not explain (another cause, or an effect the model
  // lacks), not a contradiction.
  auto reading = [&](double score, const std::string& effect) -> std::string {
    if (!(score > 3.0)) return "no structure beyond a complete model's";
    if (r.verdict.missingEffect && *r.verdict.missingEffect == effect) return "agrees with the verdict";
    if (std::find(r.model.begin(), r.model.end(), effect) != r.model.end())
      return effect + " is in the model already: what is left is another cause";
    for (const auto& c : r.candidates)
      if (c.effect == effect)
        return "structure is there, but " + effect + " does not explain it (delta BIC " + fmt(c.deltaBic) +
               ", excess removed: " + excessRemovedCell(c, r.candidateBaseChi2Dof, r.candidateBaseDof, noiseSamplesOf(r)) +
               "): another cause" + (r.verdict.unexplained ? ", or an effect the vocabulary lacks" : "");
    if (!effect.empty()) return effect + " was not tried as a candidate";
    // No effect of the vocabulary makes this structure: only residuals the
    // verdict leaves unexplained are outside it.
    if (r.verdict.unexplained) return "structure outside the vocabulary (a plugin effect may explain it)";
    if (r.verdict.missingEffect)
      return "left by the missing " + *r.verdict.missingEffect + ": look again with it in the model";
    return "within what the noise explains overall (the verdict's bound): nothing is missing";
  };
  struct Row {
    const char* name;
    double value;
    std::string effect, suggests;
  };
  const Row rows[] = {{"profile asymmetry", sc.profileAsymmetry, "response_curve", "response_curve"},
                      {"tail excess", sc.tailExcess, "gaussian_blur", "gaussian_blur"},
                      {"width vs position", sc.widthVsPosition, "defocus_gradient", "defocus_gradient"},
                      {"side curvature", sc.sideCurvature, "lens_distortion", "lens_distortion"},
                      {"level variation", sc.levelVariation, "vignetting", "vignetting"},
                      {"horizontal asymmetry", sc.horizontalAsymmetry, "", "charge moving sideways (a plugin effect)"}};
  o << "<h2>Structure in the residuals</h2><table><tr><th>score</th><th>value</th><th>suggests</th><th>reading</th></tr>";
  for (const Row& row : rows)
    o << "<tr><td>" << esc(row.name) << "</td><td>" << fmt(row.value) << "</td><td>" << esc(row.suggests)
      << "</td><td style='text-align:left'>" << esc(reading(row.value, row.effect)) << "</td></tr>";
  o << "</table><p><small>z-like scores: about 0..3 for a complete model; a score says where the residuals have "
       "structure, the candidates' refits say which effect removes it</small></p>";

  o << "<h2>Residual images (worst frames first; z = residual / sigma, blue &lt; 0 &lt; red, clipped at 4)</h2>";
  for (size_t k = 0; k < r.analysis.images.size() && k < 4; ++k)
    o << "<div class='fig'>" << residualImage(r.analysis.images[k]) << "<p>frame " << r.analysis.images[k].frameIndex
      << "</p></div>";
  o << "<h2>Worst edge profiles against the model</h2>";
  for (size_t k = 0; k < r.analysis.profiles.size() && k < 6; ++k) {
    const auto& p = r.analysis.profiles[k];
    Series obs{{}, "#36c", false, "measured"}, pred{{}, "#c33", true, "model"};
    for (const auto& q : p.points) obs.pts.push_back({q.sPx, q.observedDn}), pred.pts.push_back({q.sPx, q.predictedDn});
    o << "<div class='fig'>" << plot({obs, pred}, "s (px)", "DN", 360, 220) << "<p>frame " << p.frameIndex << ", "
      << esc(p.edge) << " sector " << p.sector << ", chi2/px " << fmt(p.chi2PerPixel) << "</p></div>";
  }
  o << "<h2>Blur width against direction</h2>";
  int shown = 0;
  for (const auto& f : r.frames) {
    if (f.status != "ok" || shown >= 4) continue;
    ++shown;
    double rr = 0, l = 0, th = 0;
    for (const auto& [n, v] : f.params) {
      if (n == "r_px") rr = v;
      if (n == "l_px") l = v;
      if (n == "theta_rad") th = v;
    }
    Series meas{{}, "#36c", false, "estimator (per profile)"}, curve{{}, "#c33", true, "model r + l|cos(phi - theta)|"};
    for (const auto& [phi, w] : f.measuredWidths) meas.pts.push_back({phi, w});
    for (int k = 0; k <= 90; ++k) {
      const double phi = -M_PI + 2 * M_PI * k / 90;
      curve.pts.push_back({phi, rr + l * std::abs(std::cos(phi - th))});
    }
    o << "<div class='fig'>" << plot({meas, curve}, "normal angle (rad)", "width (px)", 360, 220) << "<p>frame "
      << f.index << "</p></div>";
  }
  if (r.motionFromExposure) {
    Series s{{}, "#36c", false, "frames"}, diag{{}, "#999", true, "y = x"};
    double mx = 0;
    for (const auto& f : r.frames)
      if (f.status == "ok") s.pts.push_back({f.lPredictedPx, f.lMeasuredPx}), mx = std::max(mx, f.lPredictedPx);
    diag.pts = {{0, 0}, {mx, mx}};
    o << "<h2>Motion length: measured (per frame, free) against predicted (image velocity x exposure)</h2>"
      << plot({s, diag}, "predicted l (px)", "measured l (px)");
  }
  o << "<h2>Frames</h2><table><tr><th>index</th><th>status</th><th>pixels</th><th>chi2/dof</th><th>rms (DN)</th>"
    << "<th>parameters</th></tr>";
  for (const auto& f : r.frames) {
    o << "<tr><td>" << f.index << "</td><td>" << esc(f.status) << "</td><td>" << f.pixels << "</td><td>"
      << fmt(f.chi2Dof) << "</td><td>" << fmt(f.rmsDn) << "</td><td style='text-align:left'>";
    for (const auto& [n, v] : f.params) o << esc(n) << "=" << fmt(v, 5) << " ";
    if (f.status != "ok") o << esc(f.message);
    o << "</td></tr>";
  }
  o << "</table></body></html>\n";
  return o.str();
}

Status writeHtmlReport(const DiagnoseResult& result, const std::filesystem::path& dir, const std::string& title) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return ioError(dir.string() + ": cannot create folder: " + ec.message());
  return writeFileAtomic(dir / "index.html", htmlReport(result, title));
}

}  // namespace blurmatch::estimation::diagnose
