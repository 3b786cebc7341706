// white_balance (docs/effects.md, "Colour cameras"): the camera scales R and B
// digitally before the response: a channel's linear signal, noise included, is
// multiplied by its gain (G is 1).
#include "hw_sim/effects/colour_effect.h"

namespace blurmatch::hwsim {
namespace {

class WhiteBalanceSim : public ColourSimEffect {
 public:
  WhiteBalanceSim() {
    spec_.name = "white_balance";
    spec_.cause = "the camera scales R and B digitally before the response";
    spec_.does = "a channel's linear signal, noise included, is multiplied by its gain";
    spec_.scope = vocab::Scope::kSession;
    spec_.stage = vocab::Stage::kCamera;
    for (int i = 0; i < 2; ++i) {
      vocab::Param g;
      g.name = i == 0 ? "g_R" : "g_B";
      g.json = "gains";
      g.jsonIndex = i;
      g.lower = 0.1, g.upper = 10.0, g.neutral = 1.0, g.step = 1e-5;
      g.meaning = i == 0 ? "R's gain relative to G" : "B's gain relative to G";
      spec_.params.push_back(g);
    }
  }
  std::string name() const override { return spec_.name; }
  const vocab::EffectSpec* spec() const override { return &spec_; }
  // params: g_R, g_B (gains).
  void channel(const SimParams& p, Channel c, ChannelOptics& o) const override {
    if (c == Channel::kR) o.gain *= p[0];
    if (c == Channel::kB) o.gain *= p[1];
  }

 private:
  vocab::EffectSpec spec_;
};

}  // namespace
}  // namespace blurmatch::hwsim

using blurmatch::hwsim::WhiteBalanceSim;
BLURMATCH_REGISTER_SIM_EFFECT(WhiteBalanceSim)
