// blurmatch demo: the fullest job that works end to end, on the simulated rig.
//
// It starts the simulated GigE Vision camera in this process, then chains the
// same verbs a user would type (capture, info, estimate, composite, diagnose),
// so that the demo runs exactly the code paths of the real commands.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "apps/sim_rig.h"
#include "apps/verb.h"
#include "config/files.h"
#include "hw_sim/scene.h"

namespace blurmatch::app {
namespace {
namespace fs = std::filesystem;

constexpr const char* kDemoStamp = ".blurmatch-demo";

// The colour camera of step 6: config/scenes/colour.yaml's lens, light and
// white balance on a smaller sensor, three frames (the demo carries its own
// copy: an installed blurmatch has no source tree beside it).
constexpr const char* kColourScene = R"(# blurmatch demo's colour camera (docs/render.md, "Colour cameras")
name: demo_colour
seed: 20261224
camera: {width: 640, height: 480, fx: 800.0, fy: 800.0, cx: 319.5, cy: 239.5,
         distortion: [0, 0, 0, 0, 0], pixel_format: BayerRG8}
marker: {size_m: 0.10, id: 7, ink_albedo: 0.05, paper_albedo: 0.85, background_albedo: 0.30}
illumination: {paper_electrons: 6000, reference_exposure_us: 8000, colour: [1.15, 1.0, 0.7]}
noise: {enabled: true, full_well_e: 10000, read_noise_e: 5.0}
timing: {start_ns: 1700000000000000000, frame_period_us: 66667}
effects:
  chromatic_aberration: {axial_px: [0.6, -0.4], lateral: [0.0004, -0.0003]}
  white_balance: {gains: [0.87, 1.43]}
frames:
  - {r_px: 1.0, l_px: 0.0, theta_rad: 0.0, rvec: [3.0, -0.2, 0.1], tvec: [-0.07, 0.02, 0.58], exposure_us: 8000, defocus_sign: 1}
  - {r_px: 2.0, l_px: 1.5, theta_rad: 0.3927, rvec: [3.0, -0.25, 0.1], tvec: [-0.06, -0.01, 0.60], exposure_us: 8000, defocus_sign: -1}
  - {r_px: 0.5, l_px: 3.0, theta_rad: 2.3562, rvec: [3.1, 0.1, 0.0], tvec: [-0.05, 0.03, 0.62], exposure_us: 8000, defocus_sign: 1}
)";

// examples/objects/grid_cube.*: the seed's cube with grid patterns, coloured.
constexpr const char* kCubeObj = R"(# The seed's cube with grid patterns, coloured (examples/objects/grid_cube.obj)
mtllib grid_cube.mtl
v 1.1 -0.5 0
v 2.1 -0.5 0
v 2.1 0.5 0
v 1.1 0.5 0
v 1.1 -0.5 1
v 2.1 -0.5 1
v 2.1 0.5 1
v 1.1 0.5 1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl red
f 1/1 4/2 3/3 2/4
f 5/1 6/2 7/3 8/4
usemtl green
f 1/1 2/2 6/3 5/4
f 3/1 4/2 8/3 7/4
usemtl blue
f 4/1 1/2 5/3 8/4
f 2/1 3/2 7/3 6/4
)";
constexpr const char* kCubeMtl = R"(newmtl red
Kd 0.90 0.25 0.20
map_Kd grid_cube.png
newmtl green
Kd 0.25 0.80 0.30
map_Kd grid_cube.png
newmtl blue
Kd 0.25 0.40 0.90
map_Kd grid_cube.png
)";

// The grid texture: white cells, dark lines 0.04 of a side wide, 4 x 4 cells.
cv::Mat gridTexture() {
  constexpr int kSide = 128, kCell = kSide / 4;
  cv::Mat t(kSide, kSide, CV_8UC1);
  auto line = [&](int i) {
    const int m = i % kCell;
    return std::min(m, kCell - m) <= 2;
  };
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x) t.at<uint8_t>(y, x) = line(x) || line(y) ? 40 : 255;
  return t;
}

struct Step {
  std::string title;  // empty: continues the previous step
  std::vector<std::string> args;
};

class DemoVerb : public Verb {
 public:
  std::string name() const override { return "demo"; }
  std::string summary() const override { return "Run the whole simulated rig end to end (start here)"; }
  int order() const override { return 1; }
  void configure(CLI::App& cmd) override {
    cmd.description(
        "Runs the simulated rig from end to end and leaves every product in one folder:\n"
        "  1. marker/       the marker, printable (SVG in millimetres) and as PNG     (blurmatch marker)\n"
        "  2. capture/      a triggered capture session: hw_sim's camera served over GigE Vision\n"
        "                   on loopback, fired by the simulated trigger line            (blurmatch capture)\n"
        "  3.               the session validated and summarised                      (blurmatch info)\n"
        "  4. estimate.*    defocus, motion blur and blur-free pose per frame          (blurmatch estimate)\n"
        "  5. diagnosis/    the model against the pixels: where it fails, which effect is missing,\n"
        "                   an HTML report (diagnosis/index.html)                     (blurmatch diagnose)\n"
        "  6. composite/    a virtual twin of the marker drawn with the same blur      (blurmatch composite)\n"
        "     colour/       a colour camera simulated, estimated on its Bayer mosaic, a coloured\n"
        "                   grid cube composited, each channel with its own blur      (simulate, estimate,\n"
        "                                                                              composite)\n"
        "  7. live/         the live rig headless: capture, estimate, composite at once (blurmatch run)\n"
        "  8. truth/        the same scene rendered straight to a session with its truth, and the\n"
        "                   estimator's error against that truth                       (blurmatch simulate)\n"
        "Each step prints the command that does it alone. The simulated camera needs a loopback\n"
        "address it can serve on (127.0.0.2, added as root with `ip addr add 127.0.0.2/8 dev lo`,\n"
        "or 127.0.0.1); without one, step 2 is skipped with the reason. Running the demo again\n"
        "replaces the folder only if an earlier demo made it.\n"
        "Example: blurmatch demo --out demo-out");
    cmd.add_option("--out", out_, "Folder for everything the demo makes")->capture_default_str();
    cmd.add_option("--scene", scene_, "Scene file for the simulated rig (default: the embedded scene, "
                                      "config/scenes/default.yaml)")
        ->check(CLI::ExistingFile);
    cmd.add_option("--frames", frames_, "Frames to capture")->capture_default_str()->check(CLI::Range(1, 10000));
    cmd.add_option("--jobs", jobs_, "Frames rendered in parallel")->capture_default_str()->check(CLI::Range(1, 64));
  }

  int run() override {
    std::error_code ec;
    if (fs::exists(out_, ec)) {
      if (!fs::exists(out_ / kDemoStamp, ec) && !fs::is_empty(out_, ec)) {
        return reportError(name(), invalidArgument(out_.string() + ": exists and was not made by `blurmatch demo`; "
                                                                   "choose another --out or remove it"));
      }
      fs::remove_all(out_, ec);
      if (ec) return reportError(name(), ioError(out_.string() + ": cannot remove: " + ec.message()));
    }
    fs::create_directories(out_ / "marker", ec);
    if (ec) return reportError(name(), ioError(out_.string() + ": cannot create: " + ec.message()));
    std::ofstream(out_ / kDemoStamp) << "made by blurmatch demo\n";

    const std::string sceneName = scene_.empty() ? "the embedded default scene" : scene_;
    auto scene = loadSceneOrDefault(scene_);
    if (!scene) return reportError(name(), scene.status());
    const std::string id = std::to_string(scene->marker.id);
    const std::string sizeMm = formatNumber(scene->marker.sizeM * 1000.0);

    step("Printing the marker (id " + id + ", the scene's marker)");
    if (int rc = runStep({"marker", "--id", id, "--size-mm", sizeMm, "--out",
                          (out_ / "marker" / ("marker-" + id + ".svg")).string()});
        rc != kExitOk)
      return rc;
    if (int rc = runStep({"marker", "--id", id, "--size-mm", sizeMm, "--dpi", "300", "--out",
                          (out_ / "marker" / ("marker-" + id + ".png")).string()});
        rc != kExitOk)
      return rc;

    step("Triggered capture from the simulated GigE Vision camera (" + sceneName + ")");
    const fs::path captured = out_ / "capture";
    bool haveCapture = false;
    if (int rc = capture(*scene, captured, &haveCapture); rc != kExitOk) return rc;

    const fs::path truthSession = out_ / "truth";
    const fs::path session = haveCapture ? captured : truthSession;
    if (!haveCapture) {
      std::cout << "  (rendering the scene straight to a session instead)\n";
      if (int rc = simulate(truthSession); rc != kExitOk) return rc;
    }

    step("Reading the session back and validating every frame");
    if (int rc = runStep({"info", session.string()}); rc != kExitOk) return rc;

    step("Estimating blur and pose in every frame");
    if (int rc = runStep({"estimate", session.string(), "--json", (out_ / "estimate.json").string(), "--csv",
                          (out_ / "estimate.csv").string()});
        rc != kExitOk)
      return rc;

    step("Diagnosing the image-formation model against the frames");
    if (int rc = runStep({"diagnose", session.string(), "--report", (out_ / "diagnosis").string(), "--json",
                          (out_ / "diagnosis.json").string()});
        rc != kExitOk)
      return rc;

    step("Compositing a virtual twin of the marker with the estimated blur; then a colour camera");
    if (int rc = runStep({"composite", session.string(), "--object", "twin", "--estimate",
                          (out_ / "estimate.json").string(), "--out", (out_ / "composite").string()});
        rc != kExitOk)
      return rc;
    if (int rc = colourScene(); rc != kExitOk) return rc;

    step("Live: capture, estimate and composite at once, headless");
    if (haveCapture) {
      if (int rc = runStep({"run", "--sim", scene_.empty() ? "default" : scene_, "--frames", std::to_string(frames_),
                            "--headless", "--out", (out_ / "live").string()});
          rc != kExitOk)
        return rc;
    } else {
      std::cout << "  skipped: it needs the simulated camera, which has no address to serve on\n";
    }

    step("The estimator against the simulator's truth");
    if (haveCapture) {
      if (int rc = simulate(truthSession); rc != kExitOk) return rc;
    }
    if (int rc = runStep({"estimate", truthSession.string(), "--json", (out_ / "truth-estimate.json").string()});
        rc != kExitOk)
      return rc;

    std::cout << "\nDone. Everything is in " << out_.string() << "/:\n"
              << "  marker/marker-" << id << ".svg   print it at 100% scale (the black square is " << sizeMm
              << " mm)\n"
              << (haveCapture ? "  capture/              the triggered capture session (rig/ holds its rig.yaml and "
                                "calibration.yaml)\n"
                              : "")
              << "  estimate.json         per-frame r, l, theta with covariance, pose, corners (estimate.csv too)\n"
              << "  diagnosis/index.html  the model against the measurements (open it in a browser)\n"
              << "  composite/contact.png the frames with the blurred virtual twin\n"
              << "  colour/composite/     a colour (BayerRG8) camera's frames with a coloured grid cube, each channel\n"
              << "                        with its own blur (contact.png, preview/ demosaiced; frames/ the raw mosaic)\n"
              << (haveCapture ? "  live/live/            the live view's frames (overlay: PSF, fit status); live/session the "
                                "session it recorded\n"
                              : "")
              << "  truth/                the scene rendered with truth.jsonl; truth-estimate.json\n";
    return kExitOk;
  }

 private:
  void step(const std::string& title) { std::cout << "\n[" << ++shown_ << "/8] " << title << "\n"; }

  int runStep(const std::vector<std::string>& args) {
    std::cout << "  $ blurmatch";
    for (const auto& a : args) std::cout << " " << a;
    std::cout << "\n" << std::flush;
    int rc = runCommandLine(args);
    std::cout << std::flush;
    if (rc == kExitLosses) {
      // A complete, valid session that lost frames: the demo goes on with it, and says so.
      std::cout << "  (the session is complete but lost frames: see its frames.jsonl)\n";
      return kExitOk;
    }
    if (rc != kExitOk)
      std::cerr << "blurmatch demo: error: step `blurmatch " << args.front() << "` failed (exit " << rc
                << "); the products so far are in " << out_.string() << "\n";
    return rc == kExitOk ? kExitOk : kExitFailed;
  }

  // A colour camera beside the monochrome one: its scene simulated, estimated
  // on its raw mosaic, the coloured grid cube composited into the mosaic.
  int colourScene() {
    const fs::path dir = out_ / "colour";
    std::error_code ec;
    fs::create_directories(dir / "object", ec);
    if (ec) return reportError(name(), ioError(dir.string() + ": cannot create: " + ec.message()));
    for (const auto& [file, text] : {std::pair{dir / "scene.yaml", kColourScene},
                                     std::pair{dir / "object" / "grid_cube.obj", kCubeObj},
                                     std::pair{dir / "object" / "grid_cube.mtl", kCubeMtl}})
      if (Status s = writeFileAtomic(file, text); !s.isOk()) return reportError(name(), s);
    if (Status s = writePngGray(dir / "object" / "grid_cube.png", gridTexture()); !s.isOk())
      return reportError(name(), s);
    std::cout << "  a colour camera (BayerRG8, the lens's chromatic aberration, white balance): "
              << (dir / "scene.yaml").string() << "\n";
    if (int rc = runStep({"simulate", "--scene", (dir / "scene.yaml").string(), "--out", (dir / "session").string(),
                          "--jobs", std::to_string(jobs_)});
        rc != kExitOk)
      return rc;
    // The simulated lens's axial chromatic aberration is known: the focus side too.
    if (int rc = runStep({"estimate", (dir / "session").string(), "--axial-ca", "0.6,-0.4", "--json",
                          (dir / "estimate.json").string()});
        rc != kExitOk)
      return rc;
    return runStep({"composite", (dir / "session").string(), "--object", (dir / "object" / "grid_cube.obj").string(),
                    "--estimate", (dir / "estimate.json").string(), "--out", (dir / "composite").string()});
  }

  int simulate(const fs::path& dir) {
    std::vector<std::string> args = {"simulate", "--out", dir.string(), "--jobs", std::to_string(jobs_)};
    if (!scene_.empty()) args.insert(args.begin() + 1, {"--scene", scene_});
    return runStep(args);
  }

  // Serves the scene on a loopback address and captures from it with the sim
  // trigger, through the `capture` verb. *captured false: no address to serve on.
  int capture(const hwsim::Scene& scene, const fs::path& dir, bool* captured) {
    auto rig = startSimRig(scene, out_ / "rig", 10.0, "DEMO", std::cout);
    if (!rig) {
      if (rig.status().code() != StatusCode::kUnavailable) return reportError(name(), rig.status());
      std::cout << "  skipped: " << rig.status().message() << "\n";
      return kExitOk;
    }
    int rc = runStep({"capture", "--rig", rig->rigFile.string(), "--frames", std::to_string(frames_), "--out",
                      dir.string()});
    if (rc != kExitOk) return rc;
    *captured = true;
    return kExitOk;
  }

  fs::path out_ = "demo-out";
  std::string scene_;
  int frames_ = 12;
  int jobs_ = 2;
  int shown_ = 0;
};

BLURMATCH_REGISTER_VERB(DemoVerb)

}  // namespace
}  // namespace blurmatch::app
