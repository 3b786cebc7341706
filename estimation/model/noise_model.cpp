#include "estimation/model/noise_model.h"

#include <algorithm>
#include <cmath>

namespace blurmatch::estimation::model {

double NoiseModel::varianceDn2(double levelDn) const {
  // Never below the quantisation floor (1/12 DN^2), whatever the slope.
  return std::max(1.0 / 12.0, readDn * readDn + shotDn2PerDn * std::max(0.0, levelDn));
}

double NoiseModel::sigmaDn(double levelDn) const { return std::sqrt(std::max(1e-6, varianceDn2(levelDn))); }

Expected<NoiseModel> measureNoise(const std::vector<PlateauNoise>& plateaus) {
  double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  int samples = 0;
  for (const auto& p : plateaus) {
    if (p.pairs < 20) continue;
    const double w = p.pairs;
    sw += w, sx += w * p.meanDn, sy += w * p.varianceDn2, sxx += w * p.meanDn * p.meanDn,
        sxy += w * p.meanDn * p.varianceDn2;
    samples += p.pairs;
  }
  if (sw == 0) return invalidArgument("no flat plateau of ink or paper with 20 pixel pairs to measure the noise on");
  NoiseModel m;
  m.samples = samples;
  const double det = sw * sxx - sx * sx;
  double a = sy / sw, b = 0;
  if (det > 1e-9 * sw * sxx) {
    b = (sw * sxy - sx * sy) / det;
    a = (sy - b * sx) / sw;
  }
  // A negative slope is kept: it is what the plateaus measure when the camera's
  // response is not linear (gamma > 1 amplifies the dark level's noise), and the
  // line through the two plateaus is then the best measured noise curve between
  // them. It is reported as it is (a hint of a response curve, not an error).
  if (a < 1e-4) {
    // Refit the slope alone through a floor of 1e-4 DN^2.
    a = 1e-4;
    b = std::max(0.0, (sxy - a * sx) / std::max(sxx, 1e-12));
  }
  m.readDn = std::sqrt(a);
  m.shotDn2PerDn = b;
  return m;
}

}  // namespace blurmatch::estimation::model
