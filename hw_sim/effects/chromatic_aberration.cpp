// chromatic_aberration (docs/effects.md, "Colour cameras"): the lens bends red,
// green and blue differently. Axial: channel c's signed defocus radius is
// s * r_px + d_c (s = the frame's defocus_sign; the disk's radius is its
// absolute value). Lateral: channel c's image point is p0 + (1 + m_c) (p - p0)
// about the principal point p0. Green is the reference (d_G = m_G = 0).
// The renderer draws each channel through its own PSF and magnification.
#include "hw_sim/effects/colour_effect.h"

namespace blurmatch::hwsim {
namespace {

vocab::Param listedParam(const std::string& name, const std::string& key, int index, const std::string& unit,
                         double bound, const std::string& meaning) {
  vocab::Param p;
  p.name = name;
  p.unit = unit;
  p.lower = -bound, p.upper = bound, p.neutral = 0.0;
  p.step = unit == "px" ? 1e-4 : 1e-7;
  p.json = key;
  p.jsonIndex = index;
  p.meaning = meaning;
  return p;
}

class ChromaticAberrationSim : public ColourSimEffect {
 public:
  ChromaticAberrationSim() {
    spec_.name = "chromatic_aberration";
    spec_.cause = "the lens bends red, green and blue differently";
    spec_.does =
        "axial: each channel has its own plane of best focus, so its own defocus; lateral: each channel has its own "
        "magnification about the principal point, so colour fringes grow towards the corners";
    spec_.scope = vocab::Scope::kSession;
    spec_.stage = vocab::Stage::kOptics;
    spec_.params = {
        listedParam("d_R", "axial_px", 0, "px", 10.0, "R's defocus radius minus the green's: s * r_px + d_R"),
        listedParam("d_B", "axial_px", 1, "px", 10.0, "B's defocus radius minus the green's: s * r_px + d_B"),
        listedParam("m_R", "lateral", 0, "", 0.05, "R's magnification about the principal point: 1 + m_R"),
        listedParam("m_B", "lateral", 1, "", 0.05, "B's magnification about the principal point: 1 + m_B")};
  }
  std::string name() const override { return spec_.name; }
  const vocab::EffectSpec* spec() const override { return &spec_; }
  // params: d_R, d_B (axial_px), m_R, m_B (lateral).
  void channel(const SimParams& p, Channel c, ChannelOptics& o) const override {
    if (c == Channel::kR) o.axialPx += p[0], o.lateral += p[2];
    if (c == Channel::kB) o.axialPx += p[1], o.lateral += p[3];
  }

 private:
  vocab::EffectSpec spec_;
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::ChromaticAberrationSim;
BLURMATCH_REGISTER_SIM_EFFECT(ChromaticAberrationSim)
