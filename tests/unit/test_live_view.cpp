// The live view's rig mailbox (apps/live_view.h): frames of several cameras
// gathered by trigger, a trigger shown when every camera has its frame, when
// each camera without one has answered a later trigger, after the patience, or
// once closed; the newest ready trigger shown and the older ones skipped.
#include <chrono>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "apps/live_view.h"

namespace blurmatch::app {
namespace {

using std::chrono::milliseconds;

cv::Mat frame(int value) { return cv::Mat(4, 4, CV_8UC1, cv::Scalar(value)); }

TEST(RigMailbox, ATriggerIsShownWhenEveryCameraHasItsFrame) {
  RigMailbox box(2);
  box.put(0, 0, 10, frame(1));
  EXPECT_FALSE(box.take(milliseconds(0), milliseconds(1000))) << "camera 1 has not answered trigger 0 yet";
  box.put(1, 0, 20, frame(2));
  auto set = box.take(milliseconds(0), milliseconds(1000));
  ASSERT_TRUE(set);
  EXPECT_EQ(set->key, 0);
  ASSERT_TRUE(set->frames[0] && set->frames[1]);
  EXPECT_EQ(set->frames[0]->index, 10);
  EXPECT_EQ(set->frames[1]->index, 20);
  EXPECT_EQ(set->frames[1]->image.at<uint8_t>(0, 0), 2);
  EXPECT_FALSE(box.take(milliseconds(0), milliseconds(1000))) << "taken once";
  EXPECT_EQ(box.offered(), 2);
  EXPECT_EQ(box.skipped(), 0);
}

TEST(RigMailbox, ACameraThatAnsweredALaterTriggerWillNotSendTheEarlierOne) {
  RigMailbox box(2);
  box.put(0, 1, 1, frame(1));
  box.put(1, 2, 1, frame(2));  // camera 1 missed trigger 1
  auto set = box.take(milliseconds(0), milliseconds(1000));
  ASSERT_TRUE(set);
  EXPECT_EQ(set->key, 1) << "trigger 2 still waits for camera 0";
  EXPECT_TRUE(set->frames[0]);
  EXPECT_FALSE(set->frames[1]);
  box.put(0, 2, 2, frame(3));
  set = box.take(milliseconds(0), milliseconds(1000));
  ASSERT_TRUE(set);
  EXPECT_EQ(set->key, 2);
  EXPECT_TRUE(set->frames[0] && set->frames[1]);
}

TEST(RigMailbox, ACameraThatStoppedHoldsATriggerNoLongerThanThePatience) {
  RigMailbox box(2);
  box.put(0, 3, 3, frame(1));
  const auto t0 = std::chrono::steady_clock::now();
  auto set = box.take(milliseconds(2000), milliseconds(30));
  const auto waited = std::chrono::steady_clock::now() - t0;
  ASSERT_TRUE(set);
  EXPECT_EQ(set->key, 3);
  EXPECT_FALSE(set->frames[1]);
  EXPECT_GE(waited, milliseconds(30));
  EXPECT_LT(waited, milliseconds(1500)) << "woken for the patience, not at the end of the wait";
}

TEST(RigMailbox, TheNewestReadyTriggerIsShownAndTheOlderOnesSkipped) {
  RigMailbox box(2);
  for (int k = 4; k <= 6; ++k)
    for (size_t c = 0; c < 2; ++c) box.put(c, k, k, frame(k));
  auto set = box.take(milliseconds(0), milliseconds(1000));
  ASSERT_TRUE(set);
  EXPECT_EQ(set->key, 6);
  EXPECT_EQ(box.skipped(), 4) << "triggers 4 and 5, two frames each";
  EXPECT_EQ(box.offered(), 6);
  EXPECT_FALSE(box.take(milliseconds(0), milliseconds(1000)));
}

TEST(RigMailbox, ClosedEveryHeldTriggerIsReady) {
  RigMailbox box(3);
  box.put(2, 7, 7, frame(1));
  EXPECT_FALSE(box.take(milliseconds(0), milliseconds(1000)));
  box.close();
  auto set = box.take(milliseconds(0), milliseconds(1000));
  ASSERT_TRUE(set);
  EXPECT_EQ(set->key, 7);
  EXPECT_FALSE(set->frames[0]);
  EXPECT_TRUE(set->frames[2]);
}

// The live overlay of a colour frame: a Bayer mosaic shown demosaiced (a red
// scene is red on screen), a mono frame grey as before.
TEST(LiveOverlay, ABayerFrameIsShownInColourAMonoFrameGrey) {
  cv::Mat mosaic(120, 160, CV_8UC1);
  for (int y = 0; y < mosaic.rows; ++y)
    for (int x = 0; x < mosaic.cols; ++x)  // BayerRG: R at (even x, even y), B at (odd, odd)
      mosaic.at<uint8_t>(y, x) = (x % 2 == 0 && y % 2 == 0) ? 220 : 20;
  FrameComposite composite;
  composite.image = mosaic;
  composite.facts.status = "no_marker";
  composite.why = "no marker";
  const cv::Mat colour = drawLiveOverlay(composite, 255.0, 3, "exact", LiveCounters{}, "BayerRG8");
  ASSERT_EQ(colour.type(), CV_8UC3);
  const cv::Vec3b c = colour.at<cv::Vec3b>(100, 140);  // below the text
  EXPECT_NEAR(c[2], 220, 3);
  EXPECT_NEAR(c[1], 20, 3);
  EXPECT_NEAR(c[0], 20, 3);
  const cv::Mat grey = drawLiveOverlay(composite, 255.0, 3, "exact", LiveCounters{});
  EXPECT_EQ(grey.at<cv::Vec3b>(100, 140), cv::Vec3b(220, 220, 220));  // an R site's sample, as grey
  EXPECT_EQ(grey.at<cv::Vec3b>(101, 141), cv::Vec3b(20, 20, 20));     // a B site's
}

}  // namespace
}  // namespace blurmatch::app
