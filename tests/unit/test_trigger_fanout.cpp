// acquisition/trigger_fanout.h: one trigger output, a view per camera.
#include "acquisition/trigger_fanout.h"

#include <gtest/gtest.h>

namespace blurmatch::acquisition {
namespace {

// A trigger whose edges the test fires by hand.
class HandTrigger final : public TriggerBackend {
 public:
  int* starts;
  int* stops;
  std::vector<TriggerEdge>* fired;
  HandTrigger(int* a, int* b, std::vector<TriggerEdge>* f) : starts(a), stops(b), fired(f) {}
  std::string name() const override { return "hand"; }
  Status start(double, double) override {
    ++*starts;
    return Status::ok();
  }
  void stop() override { ++*stops; }
  std::vector<TriggerEdge> takeEdges() override {
    auto out = *fired;
    total += static_cast<int64_t>(out.size());
    fired->clear();
    return out;
  }
  std::vector<StrobePulse> takeStrobes() override { return {}; }
  int64_t edgesFired() const override { return total; }
  int64_t total = 0;
};

TEST(TriggerFanout, StartsWhenEveryCameraListensAndGivesEveryoneTheSameEdges) {
  int starts = 0, stops = 0;
  std::vector<TriggerEdge> fired;
  auto views = shareTrigger(std::make_unique<HandTrigger>(&starts, &stops, &fired), 3);
  ASSERT_EQ(views.size(), 3u);
  ASSERT_TRUE(views[0]->start(30, 100).isOk());
  ASSERT_TRUE(views[1]->start(30, 100).isOk());
  EXPECT_EQ(starts, 0) << "not before the last camera listens";
  ASSERT_TRUE(views[2]->start(30, 100).isOk());
  EXPECT_EQ(starts, 1);
  fired = {{0, 100}, {1, 200}};
  EXPECT_EQ(views[1]->takeEdges().size(), 2u);
  fired = {{2, 300}};
  EXPECT_EQ(views[0]->takeEdges().size(), 3u) << "edges taken by one view are kept for the others";
  // The first camera to stop ends the pulses; the last edge goes to every view.
  fired = {{3, 400}};
  views[0]->stop();
  EXPECT_EQ(stops, 1);
  fired = {{4, 500}};  // after the stop: nobody's
  EXPECT_EQ(views[1]->takeEdges().size(), 2u);
  EXPECT_EQ(views[2]->takeEdges().size(), 4u);
  EXPECT_EQ(views[0]->takeEdges().size(), 1u) << "edge 3, fired before its own stop";
  for (auto& v : views) EXPECT_EQ(v->edgesFired(), 4);
  views[1]->stop();
  views[2]->stop();
  EXPECT_EQ(stops, 1) << "stopped once";
}

}  // namespace
}  // namespace blurmatch::acquisition
