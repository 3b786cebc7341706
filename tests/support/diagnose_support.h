// Small hw_sim sessions (in memory) for the diagnose tests: 320x240, a few
// frames, fixed seeds, rendered by hw_sim's brute-force renderer with one
// hidden effect.
#pragma once

#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "estimation/diagnose/diagnose.h"
#include "estimation/diagnose/session_fit.h"
#include "estimation/model/effect.h"
#include "estimation/model/noise_model.h"
#include "estimation/model/pixel_selection.h"
#include "hw_sim/renderer.h"
#include "hw_sim/sensor.h"

namespace blurmatch::testing {

struct HiddenEffects {
  std::optional<double> gamma;                     // response_curve
  std::optional<std::array<double, 2>> vignetting; // k1, k2
  std::optional<double> focusM;                    // defocus_gradient
  std::optional<double> sigmaPx;                   // gaussian_blur
  std::optional<std::array<double, 5>> distortion; // lens_distortion
  std::optional<double> crosstalk;                 // sensor_crosstalk (outside the vocabulary)
};

struct SimShot {
  std::array<double, 3> rvec, tvec;
  double r, l, theta;
};

inline std::vector<SimShot> defaultShots(int variant) {
  constexpr double pi = std::numbers::pi;
  std::vector<SimShot> all = {
      {{pi + 0.25, 0.15, 0.1}, {0.004, -0.002, 0.50}, 1.5, 1.0, 0.6},
      {{pi - 0.2, -0.25, 0.6}, {-0.008, 0.004, 0.52}, 2.5, 0.5, 2.0},
      {{pi + 0.1, 0.3, -0.3}, {0.010, 0.006, 0.49}, 1.0, 2.0, 1.2},
      {{pi - 0.3, 0.1, 1.2}, {-0.004, -0.006, 0.51}, 2.0, 1.5, 0.2},
  };
  std::vector<SimShot> out;
  for (int i = 0; i < 3; ++i) out.push_back(all[(i + variant) % all.size()]);
  return out;
}

// `sensor` and `paperElectrons` (the paper's mean electrons): the model-loop
// tests' noise unless given.
inline estimation::diagnose::InputSession renderSession(const HiddenEffects& fx, const std::vector<SimShot>& shots,
                                                        uint64_t seed, int width = 320, int height = 240,
                                                        const hwsim::SensorModel& sensor = {},
                                                        double paperElectrons = 6000) {
  hwsim::PinholeCamera cam;
  cam.width = width, cam.height = height;
  cam.fx = cam.fy = 500 * width / 320.0;
  cam.cx = (width - 1) / 2.0, cam.cy = (height - 1) / 2.0;
  hwsim::PinholeCamera renderCam = cam;
  if (fx.distortion) renderCam.distortion = *fx.distortion;
  hwsim::MarkerLook look;
  look.id = 93;
  look.sizeM = 0.1;
  estimation::diagnose::InputSession s;
  s.camera = {cam.fx, cam.fy, cam.cx, cam.cy, {}};
  s.width = width, s.height = height, s.bitDepth = 8, s.markerSizeM = 0.1, s.markerId = 93;
  int64_t index = 0;
  for (const auto& shot : shots) {
    hwsim::OpticalFrame of;
    of.rvec = shot.rvec, of.tvec = shot.tvec;
    of.psf.rPx = shot.r, of.psf.lPx = shot.l, of.psf.thetaRad = shot.theta;
    if (fx.sigmaPx) of.psf.gaussianSigmaPx = *fx.sigmaPx;
    if (fx.focusM) of.defocusFocusM = *fx.focusM;
    auto optical = hwsim::renderOptical(renderCam, look, of);
    EXPECT_TRUE(optical.hasValue()) << optical.status().toString();
    if (!optical) continue;
    hwsim::SensorEffects se;
    if (fx.vignetting)
      EXPECT_TRUE(se.effects.set("vignetting", {(*fx.vignetting)[0], (*fx.vignetting)[1], cam.cx, cam.cy}).isOk());
    if (fx.crosstalk) EXPECT_TRUE(se.effects.set("sensor_crosstalk", {*fx.crosstalk}).isOk());
    if (fx.gamma) EXPECT_TRUE(se.effects.set("response_curve", {*fx.gamma}).isOk());
    const cv::Mat e = hwsim::meanElectrons(*optical, paperElectrons / look.paperAlbedo, se);
    estimation::diagnose::InputFrame f;
    f.index = index++;
    f.image = hwsim::readOut(e, sensor, se, seed + 7919 * f.index);
    f.exposureUs = 8000;
    f.timestampNs = 1700000000000000000 + f.index * 33333000;
    s.frames.push_back(std::move(f));
  }
  return s;
}

// A session fit's inputs for `model` from a session rendered from `shots`:
// each frame's pixels selected at its true pose and PSF (the start), the
// session blocks at their effects' start values, the sigmas from the plateaus'
// noise at the start.
struct FitSetup {
  estimation::model::ModelCamera cam;
  std::vector<estimation::diagnose::FitFrame> frames;
  estimation::diagnose::ModelParams start;
};

inline FitSetup fitSetup(const estimation::diagnose::InputSession& s, const std::vector<SimShot>& shots,
                         const estimation::model::ForwardModel& model) {
  namespace em = estimation::model;
  FitSetup out;
  auto& cam = out.cam;
  cam.width = s.width, cam.height = s.height, cam.fx = s.camera.fx, cam.fy = s.camera.fy;
  cam.cx = s.camera.cx, cam.cy = s.camera.cy, cam.markerSizeM = 0.1, cam.markerId = 93;
  std::vector<em::PlateauNoise> plateaus;
  for (size_t i = 0; i < shots.size() && i < s.frames.size(); ++i) {
    const auto& sh = shots[i];
    const std::array<double, 6> pose{sh.rvec[0], sh.rvec[1], sh.rvec[2], sh.tvec[0], sh.tvec[1], sh.tvec[2]};
    auto px = em::selectPixels(s.frames[i].image, cam, pose, sh.r + sh.l);
    EXPECT_GT(px.pixels.size(), 500u);
    plateaus.push_back(px.ink), plateaus.push_back(px.paper);
    out.start.frames.push_back({pose[0], pose[1], pose[2], pose[3], pose[4], pose[5], sh.r, sh.l, sh.theta,
                                px.ink.meanDn, px.paper.meanDn});
    estimation::diagnose::FitFrame f;
    f.index = static_cast<int64_t>(i);
    f.pixels = std::move(px.pixels);
    out.frames.push_back(std::move(f));
  }
  for (size_t i = 0; i < model.effects().size(); ++i)
    if (model.sessionBlock(i) >= 0) out.start.session.push_back(em::startValues(*model.effects()[i]));
  auto noise = em::measureNoise(plateaus);
  EXPECT_TRUE(noise.hasValue());
  if (noise) estimation::diagnose::assignSigmas(model, cam, *noise, out.start, out.frames);
  return out;
}

}  // namespace blurmatch::testing
