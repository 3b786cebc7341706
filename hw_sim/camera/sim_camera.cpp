#include "hw_sim/camera/sim_camera.h"

#include <arpa/inet.h>
#include <arv.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string_view>
#include <vector>
#include <time.h>

#include <opencv2/core.hpp>

#include "config/log.h"
#include "hw_sim/camera/fake_registers.h"
#include "hw_sim/camera/gv_device.h"
#include "wire/trigger_wire.h"

extern const std::string_view kSimCameraXml;  // sim_camera.xml, embedded

namespace blurmatch::hwsim {
namespace {

// The fake engine's registers (arvfakecamera.h) and ours (sim_camera.xml).
constexpr guint32 kRegWidth = ARV_FAKE_CAMERA_REGISTER_WIDTH;
constexpr guint32 kRegHeight = ARV_FAKE_CAMERA_REGISTER_HEIGHT;
constexpr guint32 kRegSensorWidth = ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH;
constexpr guint32 kRegSensorHeight = ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT;
constexpr guint32 kRegExposureUs = ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US;
constexpr guint32 kRegFramePeriodUs = ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US;
constexpr guint32 kRegTriggerMode = ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE;
constexpr guint32 kRegEngineTriggerSource = ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOURCE;  // 1 = software
constexpr guint32 kRegTriggerActivation = ARV_FAKE_CAMERA_REGISTER_TRIGGER_ACTIVATION;
constexpr guint32 kRegEngineTriggerSoftware = ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOFTWARE;
constexpr guint32 kRegGainCentiDb = ARV_FAKE_CAMERA_REGISTER_GAIN_RAW;
constexpr guint32 kRegAcquisition = ARV_FAKE_CAMERA_REGISTER_ACQUISITION;  // 1 while acquiring
constexpr guint32 kRegTriggerSource = 0x400;    // 1 = Line1, 2 = Software
constexpr guint32 kRegTriggerSoftware = 0x404;  // our TriggerSoftware command
constexpr guint32 kSourceLine1 = 1, kSourceSoftware = 2;
constexpr guint32 kRegPtpEnable = 0x8100, kRegPtpStatus = 0x8104;  // GevIEEE1588, GevIEEE1588Status
constexpr guint32 kRegBalanceRatio0 = 0x8210;  // BalanceRatio of selector s at 0x8210 + 4 s (float)

// The significant bits of a format the camera serves: 10 or 12 for those Bayer
// forms (in 16-bit samples), else the sample's size.
int significantBits(uint32_t pixelFormat) {
  switch (pixelFormat) {
    case ARV_PIXEL_FORMAT_BAYER_GR_10:
    case ARV_PIXEL_FORMAT_BAYER_RG_10:
    case ARV_PIXEL_FORMAT_BAYER_GB_10:
    case ARV_PIXEL_FORMAT_BAYER_BG_10: return 10;
    case ARV_PIXEL_FORMAT_BAYER_GR_12:
    case ARV_PIXEL_FORMAT_BAYER_RG_12:
    case ARV_PIXEL_FORMAT_BAYER_GB_12:
    case ARV_PIXEL_FORMAT_BAYER_BG_12: return 12;
    default: return ARV_PIXEL_FORMAT_BIT_PER_PIXEL(pixelFormat) == 16 ? 16 : 8;
  }
}
constexpr guint32 kPtpDisabled = 0, kPtpMaster = 2;
// GigE Vision bootstrap strings (arvgvcpprivate.h, not installed).
constexpr guint32 kManufacturerOffset = 0x48, kModelOffset = 0x68, kSerialOffset = 0xd8;

ArvFakeCamera* fakeOf(void* p) { return static_cast<ArvFakeCamera*>(p); }

void setString(void* fake, guint32 address, const std::string& s, size_t size) {
  std::string padded = s.substr(0, size - 1);
  padded.resize(size, '\0');
  arv_fake_camera_write_memory(fakeOf(fake), address, static_cast<guint32>(size), padded.data());
}

}  // namespace

Status checkServableAddress(const std::string& address) {
  in_addr want{};
  if (inet_pton(AF_INET, address.c_str(), &want) != 1) return invalidArgument("\"" + address + "\" is not an IPv4 address");
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return ioError(std::string("cannot list network interfaces: ") + std::strerror(errno));
  bool found = false;
  for (ifaddrs* i = list; i; i = i->ifa_next)
    if (i->ifa_addr && i->ifa_addr->sa_family == AF_INET &&
        reinterpret_cast<sockaddr_in*>(i->ifa_addr)->sin_addr.s_addr == want.s_addr)
      found = true;
  freeifaddrs(list);
  if (!found)
    return unavailable(address + " is not an address of a network interface here; Aravis serves a camera only on one "
                       "(add it, as root: `ip addr add " + address + "/8 dev lo`)");
  return Status::ok();
}

Expected<std::unique_ptr<SimCamera>> SimCamera::start(std::unique_ptr<FrameSource> source,
                                                      const SimCameraOptions& options) {
  if (!source) return internalError("SimCamera::start without a frame source");
  BM_RETURN_IF_ERROR(checkServableAddress(options.address));
  std::unique_ptr<SimCamera> self(new SimCamera());
  self->options_ = options;
  if (self->options_.wirePort <= 0) self->options_.wirePort = wire::kTriggerWirePort;
  self->cache_ = std::make_unique<FrameCache>(std::move(source));
  FrameSource& src = self->cache_->source();
  BM_RETURN_IF_ERROR(self->cache_->prerender(options.prerenderExposuresUs));

  // The simulated GPIO wire: bound first, so that a clash fails before Aravis starts.
  self->wireFd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_in at{};
  at.sin_family = AF_INET;
  at.sin_port = htons(static_cast<uint16_t>(self->options_.wirePort));
  inet_pton(AF_INET, options.address.c_str(), &at.sin_addr);
  if (self->wireFd_ < 0 || ::bind(self->wireFd_, reinterpret_cast<sockaddr*>(&at), sizeof at) != 0)
    return ioError("cannot bind the trigger wire " + options.address + ":" + std::to_string(self->options_.wirePort) +
                   ": " + std::strerror(errno) + " (another simulated camera on this address?)");

  char path[] = "/tmp/blurmatch-simcam-XXXXXX.xml";
  int fd = mkstemps(path, 4);
  if (fd < 0) return ioError(std::string("cannot write the GenICam XML: ") + std::strerror(errno));
  bool written = ::write(fd, kSimCameraXml.data(), kSimCameraXml.size()) == static_cast<ssize_t>(kSimCameraXml.size());
  ::close(fd);
  self->xmlPath_ = path;
  if (!written) return ioError(std::string("cannot write the GenICam XML to ") + path);

  GvDeviceOptions dev;
  dev.address = options.address;
  dev.serial = options.serial;
  dev.genicamXmlPath = path;
  dev.lostPacketRatio = options.lostPacketRatio;
  dev.lossSeed = options.lossSeed;
  dev.answerResend = options.answerResend;
  dev.chunkLagFrames = options.chunkLagFrames;
  BM_ASSIGN_OR_RETURN(self->device_, GvDevice::create(dev));
  ArvFakeCamera* fake = static_cast<ArvFakeCamera*>(self->device_->fakeCamera());
  self->fakeCamera_ = fake;

  setString(fake, kManufacturerOffset, "Blurmatch", 32);
  setString(fake, kModelOffset, "SimCam", 32);
  setString(fake, kSerialOffset, options.serial, 16);
  fake_registers::write(fake, kRegSensorWidth, static_cast<guint32>(src.width()));
  fake_registers::write(fake, kRegSensorHeight, static_cast<guint32>(src.height()));
  fake_registers::write(fake, kRegWidth, static_cast<guint32>(src.width()));
  fake_registers::write(fake, kRegHeight, static_cast<guint32>(src.height()));
  fake_registers::write(fake, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT, src.bitDepth() > 8 ? ARV_PIXEL_FORMAT_MONO_16 : ARV_PIXEL_FORMAT_MONO_8);
  fake_registers::write(fake, kRegExposureUs, static_cast<guint32>(std::lround(src.nativeExposureUs())));
  fake_registers::write(fake, kRegGainCentiDb, 0);
  // BalanceRatio Red, Green, Blue (IEEE floats): neutral.
  const float neutral = 1.0f;
  guint32 neutralBits = 0;
  std::memcpy(&neutralBits, &neutral, sizeof neutralBits);
  for (guint32 c = 0; c < 3; ++c) fake_registers::write(fake, kRegBalanceRatio0 + 4 * c, neutralBits);
  fake_registers::write(fake, kRegFramePeriodUs, static_cast<guint32>(std::lround(1e6 / std::max(0.1, options.frameRateHz))));
  fake_registers::write(fake, kRegTriggerMode, 0);
  fake_registers::write(fake, kRegEngineTriggerSource, 1);  // the engine fires on its software trigger; we drive it
  fake_registers::write(fake, kRegTriggerSource, kSourceLine1);
  fake_registers::write(fake, kRegTriggerActivation, 0);
  arv_fake_camera_set_fill_pattern(
      fake,
      [](ArvBuffer* b, void* d, guint32 e, guint32 g, ArvPixelFormat f) { SimCamera::fill(b, d, e, g, f); },
      self.get());

  if (options.triggerQueue > 0) {
    self->queueCapacity_ = static_cast<size_t>(options.triggerQueue);
  } else {
    const size_t frameBytes = static_cast<size_t>(src.width()) * src.height() * (src.bitDepth() > 8 ? 2 : 1);
    self->queueCapacity_ = std::max<size_t>(2, (size_t(64) << 20) / std::max<size_t>(frameBytes, 1));
  }
  // The chunks of a frame: what fill() used (it runs just before, on the same thread).
  self->device_->setChunkSource([p = self.get()] { return p->lastChunk_; });
  BM_RETURN_IF_ERROR(self->device_->start());
  self->running_ = true;
  self->wireThread_ = std::thread([p = self.get()] { p->wireLoop(); });
  BM_LOG(Sim, Info) << "simulated camera " << self->deviceId() << " on " << options.address << " serving "
                    << src.describe() << " (" << src.width() << "x" << src.height() << ", " << src.frameCount()
                    << " frames), Line1 wire on UDP " << self->options_.wirePort;
  return self;
}

SimCamera::~SimCamera() {
  running_ = false;
  if (wireThread_.joinable()) wireThread_.join();
  device_.reset();  // stops and joins the stream thread, the fill callback's caller
  if (wireFd_ >= 0) ::close(wireFd_);
  if (!xmlPath_.empty()) std::remove(xmlPath_.c_str());
}

SimCameraStats SimCamera::stats() const {
  SimCameraStats s;
  s.framesServed = served_;
  s.edgesReceived = edges_;
  s.triggersAccepted = accepted_;
  s.triggersOverrun = overrun_;
  s.triggersQueuedMax = queuedMax_;
  s.framesUntriggered = untriggered_;
  s.renders = cache_ ? cache_->renders() : 0;
  s.serveErrors = serveErrors_;
  if (device_) s.network = device_->stats();
  return s;
}

std::vector<int64_t> SimCamera::servedTriggerIndices() const {
  std::lock_guard<std::mutex> lock(armedMutex_);
  return servedTriggers_;
}

namespace {
int64_t realtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}
}  // namespace

// The Line1 input and the TriggerSoftware command, applied to the engine.
// Each accepted edge is latched (its time is the start of exposure) into the
// camera's trigger queue; the queue's oldest is handed to the engine whenever its
// trigger register is clear, and each hand-over arms one entry that the engine's
// next frame (fill) takes. A trigger that finds the queue full is an overrun.
void SimCamera::wireLoop() {
  pollfd p{wireFd_, POLLIN, 0};
  auto latch = [this](int64_t edgeIndex, int64_t atNs) {
    if (pending_.size() >= queueCapacity_) {
      ++overrun_;  // every frame of the camera's memory is taken: ignored, as a real camera does
      return;
    }
    pending_.push_back({edgeIndex, atNs});
    if (static_cast<int64_t>(pending_.size()) > queuedMax_) queuedMax_ = static_cast<int64_t>(pending_.size());
  };
  auto dispatch = [this] {
    // AcquisitionStop (or trigger mode off) discards what is waiting, as a camera
    // does: the next acquisition starts with no frame of an old trigger.
    if (fake_registers::read(fakeCamera_, kRegTriggerMode) != 1 || fake_registers::read(fakeCamera_, kRegAcquisition) == 0) {
      if (!pending_.empty() || fake_registers::read(fakeCamera_, kRegEngineTriggerSoftware) == 1) {
        pending_.clear();
        fake_registers::write(fakeCamera_, kRegEngineTriggerSoftware, 0);
        std::lock_guard<std::mutex> lock(armedMutex_);
        armed_.clear();
      }
      return;
    }
    if (pending_.empty() || fake_registers::read(fakeCamera_, kRegEngineTriggerSoftware) == 1) return;
    {
      std::lock_guard<std::mutex> lock(armedMutex_);
      armed_.push_back(pending_.front());
    }
    pending_.pop_front();
    fake_registers::write(fakeCamera_, kRegEngineTriggerSoftware, 1);
    device_->wake();
    ++accepted_;
  };
  while (running_) {
    int n = ::poll(&p, 1, 1);
    // PTP: alone on its link, an enabled clock is the master.
    fake_registers::write(fakeCamera_, kRegPtpStatus, fake_registers::read(fakeCamera_, kRegPtpEnable) != 0 ? kPtpMaster : kPtpDisabled);
    if (fake_registers::read(fakeCamera_, kRegTriggerSoftware) == 1) {
      fake_registers::write(fakeCamera_, kRegTriggerSoftware, 0);
      if (fake_registers::read(fakeCamera_, kRegTriggerMode) == 1 && fake_registers::read(fakeCamera_, kRegTriggerSource) == kSourceSoftware)
        latch(-1, realtimeNs());
    }
    if (n > 0) {
      unsigned char d[64];
      ssize_t got;
      sockaddr_in from{};
      socklen_t fromLen = sizeof from;
      while ((got = ::recvfrom(wireFd_, d, sizeof d, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &fromLen)) > 0) {
        auto edge = wire::decodeWireEdge(d, got);
        if (!edge || edge->line != 1) continue;
        {
          // The strobe output is wired back to the trigger's side.
          std::lock_guard<std::mutex> lock(armedMutex_);
          strobeTo_ = from;
          haveStrobeTo_ = true;
        }
        ++edges_;
        bool wantRising = fake_registers::read(fakeCamera_, kRegTriggerActivation) == 0;
        if (edge->rising != wantRising) continue;
        if (fake_registers::read(fakeCamera_, kRegTriggerMode) != 1 || fake_registers::read(fakeCamera_, kRegTriggerSource) != kSourceLine1) continue;
        // Latched at the instant of the edge, as trigger hardware does.
        latch(edge->index, edge->timestampNs);
      }
    }
    dispatch();
  }
}

// Runs on the fake engine's thread for every frame. arv_buffer_get_data reports
// size 0 here (environment.md trap 5): the size comes from the image's
// width, height and pixel format, which the engine has set.
void SimCamera::fill(void* bufferPtr, void* selfPtr, uint32_t exposureUs, uint32_t gainCentiDb, uint32_t pixelFormat) {
  auto* buffer = static_cast<ArvBuffer*>(bufferPtr);
  auto* self = static_cast<SimCamera*>(selfPtr);
  if (!self) return;
  GvChunkValues chunk;
  sockaddr_in strobeTo{};
  bool strobe = false;
  {
    // The trigger this frame answers: its timestamp is the start of exposure.
    // And where the strobe output goes.
    std::lock_guard<std::mutex> lock(self->armedMutex_);
    strobe = self->haveStrobeTo_;
    strobeTo = self->strobeTo_;
    if (fake_registers::read(self->fakeCamera_, kRegTriggerMode) != 1) self->armed_.clear();
    if (self->armed_.empty()) {
      ++self->untriggered_;
    } else {
      const Armed a = self->armed_.front();
      self->armed_.pop_front();
      self->servedTriggers_.push_back(a.edgeIndex);
      arv_buffer_set_timestamp(buffer, static_cast<guint64>(a.atNs));
    }
  }
  chunk.timestampNs = arv_buffer_get_timestamp(buffer);
  const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
  const int x0 = arv_buffer_get_image_x(buffer), y0 = arv_buffer_get_image_y(buffer);
  // Mono and the Bayer mosaics are one sample a pixel: a neutral scene's mosaic
  // is the grey render itself, whatever the pattern. RGB8: three equal bytes.
  const int bytes = ARV_PIXEL_FORMAT_BIT_PER_PIXEL(pixelFormat) == 16 ? 2 : 1;
  const bool rgb = pixelFormat == ARV_PIXEL_FORMAT_RGB_8_PACKED;
  size_t ignored = 0;
  auto* data = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, &ignored)));
  if (!data || w <= 0 || h <= 0) return;
  cv::Mat packed(h, w, CV_8UC3, data);
  cv::Mat grey = rgb ? cv::Mat(h, w, CV_8UC1) : cv::Mat();
  cv::Mat out = rgb ? grey : cv::Mat(h, w, bytes == 2 ? CV_16UC1 : CV_8UC1, data);
  // Once `out` is drawn: RGB8's three channels from it.
  auto finish = [&] {
    if (rgb) cv::merge(std::vector<cv::Mat>{grey, grey, grey}, packed);
  };
  const int64_t k = self->served_++;
  FrameSource& src = self->cache_->source();
  const int index = static_cast<int>(k % src.frameCount());
  // A sequencer camera: each frame at its own exposure (the scene's), which
  // only the frame's chunk tells; else the ExposureTime in force.
  double exposure = std::max<uint32_t>(exposureUs, 1);
  if (self->options_.sequencer) exposure = src.frameExposureUs(index);
  chunk.exposureUs = exposure;
  chunk.gainDb = gainCentiDb / 100.0;
  self->lastChunk_ = chunk;
  if (strobe) {
    // ExposureActive: high from the start of exposure for the exposure time.
    const int64_t startNs = static_cast<int64_t>(chunk.timestampNs);
    const int64_t endNs = startNs + std::llround(exposure * 1000.0);
    unsigned char d[wire::kTriggerWireDatagramSize];
    for (const auto& [rising, at] : {std::pair<bool, int64_t>{true, startNs}, {false, endNs}}) {
      wire::encodeWireEdge({rising, wire::kStrobeWireLine, k, at}, d);
      ::sendto(self->wireFd_, d, sizeof d, 0, reinterpret_cast<const sockaddr*>(&strobeTo), sizeof strobeTo);
    }
  }
  auto img = self->cache_->get(index, exposure);
  if (!img) {
    ++self->serveErrors_;
    BM_LOG(Sim, Error) << "frame " << k << ": " << img.status().message() << "; served black";
    out.setTo(0);
    finish();
    return;
  }
  cv::Mat full = *img;
  // Bayer 10 and 12 hold that many bits unscaled in 16: an 8-bit source moved
  // to the top of them, a 16-bit source clamped to their range.
  const int significant = significantBits(pixelFormat);
  if (bytes == 2 && significant < 16) {
    if (full.depth() == CV_8U) full.convertTo(full, CV_16U, double(1 << (significant - 8)));
    else full = cv::min(full, double((1 << significant) - 1));
  }
  // Mono16 of an 8-bit source spans the range; Mono8 of a 16-bit source keeps the top bits.
  if (full.depth() == CV_8U && bytes == 2) full.convertTo(full, CV_16U, 257.0);
  else if (full.depth() == CV_16U && bytes == 1) full.convertTo(full, CV_8U, 1.0 / 257.0);
  if (gainCentiDb > 0) full.convertTo(full, full.depth(), std::pow(10.0, gainCentiDb / 2000.0));
  out.setTo(0);
  cv::Rect roi = cv::Rect(x0, y0, w, h) & cv::Rect(0, 0, full.cols, full.rows);
  if (roi.area() > 0) full(roi).copyTo(out(cv::Rect(roi.x - x0, roi.y - y0, roi.width, roi.height)));
  finish();
}

}  // namespace blurmatch::hwsim
