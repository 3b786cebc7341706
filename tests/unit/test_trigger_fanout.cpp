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
  std::vector<StrobePulse> takeStrobes() override {
    auto out = strobes;
    strobes.clear();
    return out;
  }
  std::vector<StrobePulse> strobes;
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

// The strobe line is one camera's: its pulses go to that camera's view alone.
TEST(TriggerFanout, TheStrobePulsesGoToTheViewOfTheCameraWiredToTheLine) {
  int starts = 0, stops = 0;
  std::vector<TriggerEdge> fired;
  auto hand = std::make_unique<HandTrigger>(&starts, &stops, &fired);
  HandTrigger* line = hand.get();
  auto views = shareTrigger(std::move(hand), 3, 1);
  for (auto& v : views) ASSERT_TRUE(v->start(30, 100).isOk());
  line->strobes = {{100, 3000}, {200, 3000}};
  EXPECT_TRUE(views[0]->takeStrobes().empty());
  EXPECT_EQ(views[1]->takeStrobes().size(), 2u);
  EXPECT_TRUE(views[2]->takeStrobes().empty());
  // Without a strobe view, every view gets them.
  auto hand2 = std::make_unique<HandTrigger>(&starts, &stops, &fired);
  HandTrigger* line2 = hand2.get();
  auto all = shareTrigger(std::move(hand2), 2);
  for (auto& v : all) ASSERT_TRUE(v->start(30, 100).isOk());
  line2->strobes = {{300, 3000}};
  EXPECT_EQ(all[0]->takeStrobes().size(), 1u);
  EXPECT_EQ(all[1]->takeStrobes().size(), 1u);
  for (auto& v : views) v->stop();
  for (auto& v : all) v->stop();
}

}  // namespace
}  // namespace blurmatch::acquisition
