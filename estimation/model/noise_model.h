// The sensor noise (Poisson-Gaussian: variance = read^2 + shot * level, in DN),
// measured from the flat plateaus of ink and paper of every frame, never fitted
// to the residuals it then judges, and held fixed through every fit.
#pragma once

#include <vector>

#include "config/status.h"
#include "estimation/model/pixel_selection.h"

namespace blurmatch::estimation::model {

struct NoiseModel {
  double readDn = 0;           // sqrt of the variance at level 0 (includes quantisation)
  double shotDn2PerDn = 0;     // variance per DN of level (1 / gain in DN per electron); negative
                               // where the response is not linear (the dark level is noisier)
  int samples = 0;             // plateau pairs used
  double varianceDn2(double levelDn) const;
  double sigmaDn(double levelDn) const;
};

// Least squares of variance against level over the plateaus (weights: pairs).
// With one distinct level the shot term is taken as 0 and the read term carries
// it. The slope is not forced positive (see noise_model.cpp); the variance never
// goes below the quantisation floor of 1/12 DN^2. InvalidArgument when there is no plateau with at least 20 pairs.
Expected<NoiseModel> measureNoise(const std::vector<PlateauNoise>& plateaus);

}  // namespace blurmatch::estimation::model
