#include "acquisition/trigger_fanout.h"

#include <algorithm>
#include <deque>
#include <mutex>
#include <string>

namespace blurmatch::acquisition {
namespace {

struct Shared {
  std::mutex mutex;
  std::unique_ptr<TriggerBackend> trigger;
  int views = 0, startedViews = 0, stoppedViews = 0;
  int strobeView = -1;  // the view given the strobe pulses; -1: every one
  bool running = false;
  Status startStatus;
  struct View {
    std::deque<TriggerEdge> edges;
    std::deque<StrobePulse> strobes;
    int64_t strobeWatermarkNs = 0;
    int64_t given = 0;
    bool stopped = false;
  };
  std::vector<View> each;

  bool getsStrobes(size_t i) const { return strobeView < 0 || static_cast<int>(i) == strobeView; }
  // Moves what the output fired into every listening view (under the lock).
  // Strobe pulses go on to a view after it stopped: they measure exposures of
  // edges fired before, whose frames that view's capture is still writing.
  // Edges only while the output runs (one fired after its stop is nobody's).
  void distribute() {
    std::vector<TriggerEdge> edges;
    if (running) edges = trigger->takeEdges();
    auto strobes = trigger->takeStrobeBatch();
    for (size_t i = 0; i < each.size(); ++i) {
      View& v = each[i];
      if (getsStrobes(i)) {
        v.strobes.insert(v.strobes.end(), strobes.pulses.begin(), strobes.pulses.end());
        v.strobeWatermarkNs = std::max(v.strobeWatermarkNs, strobes.completeThroughNs);
      }
      if (v.stopped) continue;
      v.edges.insert(v.edges.end(), edges.begin(), edges.end());
      v.given += static_cast<int64_t>(edges.size());
    }
  }
};

class TriggerView final : public TriggerBackend {
 public:
  TriggerView(std::shared_ptr<Shared> shared, int index) : shared_(std::move(shared)), index_(index) {}
  ~TriggerView() override { stop(); }
  std::string name() const override {
    return shared_->trigger->name() + " (shared by " + std::to_string(shared_->views) + " cameras)";
  }
  Status start(double rateHz, double widthUs) override {
    std::lock_guard<std::mutex> lock(shared_->mutex);
    if (started_) return internalError("a shared trigger's view started twice");
    started_ = true;
    if (++shared_->startedViews < shared_->views) return Status::ok();
    shared_->startStatus = shared_->trigger->start(rateHz, widthUs);
    shared_->running = shared_->startStatus.isOk();
    return shared_->startStatus;
  }
  void stop() override {
    std::lock_guard<std::mutex> lock(shared_->mutex);
    auto& mine = shared_->each[static_cast<size_t>(index_)];
    if (!started_ || mine.stopped) return;
    // The first camera to stop ends the pulses for all, so that every camera
    // sees the same edges: the last ones fired go to every view still open.
    if (shared_->running) {
      shared_->trigger->stop();
      shared_->distribute();
      shared_->running = false;
    }
    mine.stopped = true;
    ++shared_->stoppedViews;
  }
  std::vector<TriggerEdge> takeEdges() override { return take(&Shared::View::edges); }
  std::vector<StrobePulse> takeStrobes() override { return take(&Shared::View::strobes); }
  StrobeBatch takeStrobeBatch() override {
    std::lock_guard<std::mutex> lock(shared_->mutex);
    shared_->distribute();
    auto& v = shared_->each[static_cast<size_t>(index_)];
    StrobeBatch b;
    b.pulses.assign(v.strobes.begin(), v.strobes.end());
    v.strobes.clear();
    b.completeThroughNs = v.strobeWatermarkNs;
    return b;
  }
  bool readsStrobes() const override {
    return shared_->getsStrobes(static_cast<size_t>(index_)) && shared_->trigger->readsStrobes();
  }
  // The shared output's reader, without the lock: other views take meanwhile.
  bool settleStrobes(int limitMs) override { return !readsStrobes() || shared_->trigger->settleStrobes(limitMs); }
  int64_t edgesFired() const override {
    std::lock_guard<std::mutex> lock(shared_->mutex);
    return shared_->each[static_cast<size_t>(index_)].given;
  }

 private:
  // What the output fired since the last call, moved out of this view's queue `queue`.
  template <typename T>
  std::vector<T> take(std::deque<T> Shared::View::*queue) {
    std::lock_guard<std::mutex> lock(shared_->mutex);
    shared_->distribute();
    auto& q = shared_->each[static_cast<size_t>(index_)].*queue;
    std::vector<T> out(q.begin(), q.end());
    q.clear();
    return out;
  }
  std::shared_ptr<Shared> shared_;
  int index_;
  bool started_ = false;
};

}  // namespace

std::vector<std::unique_ptr<TriggerBackend>> shareTrigger(std::unique_ptr<TriggerBackend> trigger, int views,
                                                          int strobeView) {
  auto shared = std::make_shared<Shared>();
  shared->strobeView = strobeView;
  shared->trigger = std::move(trigger);
  shared->views = std::max(1, views);
  shared->each.resize(static_cast<size_t>(shared->views));
  std::vector<std::unique_ptr<TriggerBackend>> out;
  for (int i = 0; i < shared->views; ++i) out.push_back(std::make_unique<TriggerView>(shared, i));
  return out;
}

}  // namespace blurmatch::acquisition
