// The physical effects' vocabulary (docs/effects.md, the project's copy of the
// shared contract effects.md, version 1): each effect described once, here.
//
// An effect's description is its name, the physical cause, what it does to the
// image, its place in the order of image formation, and its parameters with
// units, bounds, neutral values, scope (per frame or per session) and JSON
// form. Everything that names effects reads this one table: configuration
// validation (config/), hw_sim's scene parser and truth.jsonl (hw_sim/), the
// model's effect registry (estimation/model/: an effect class takes its
// parameters from here, model::ParamSpec is Param), the diagnosis JSON, the
// camera model file, `diagnose --help` (describeAll()) and the docs
// (tests/unit/test_effect_vocabulary.cpp holds docs/effects.md to it, field by field).
//
// A user's plugin effect adds its own description at load time (add()); the
// built-in names never change meaning.
//
// JSON form: `"name": {"param": value, ...}`; parameters that form one list in
// the contract (lens_distortion's OpenCV coefficients) share one key, written
// as an array in their order: `"lens_distortion": {"coeffs": [k1, k2, p1, p2, k3]}`.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config/status.h"

namespace blurmatch::vocab {

enum class Scope {
  kFrame,    // one value per frame (the PSF, the levels)
  kSession,  // one value for the whole session (response, vignetting, ...)
};

// Where an effect acts in the order of image formation (effects.md).
enum class Stage { kGeometry, kOptics, kSensor, kCamera };

// What a parameter is when a scene (or a model file) leaves it out.
enum class Default {
  kRequired,        // must be given
  kValue,           // `fallback`
  kPrincipalPointX, // the camera's principal point (vignetting's centre)
  kPrincipalPointY,
  kFromLens,        // hw_sim: the scene's lens (defocus_gradient's focus distance)
};

// One parameter of an effect: the one description the vocabulary, the
// configuration, hw_sim, the docs and the model's fit all read (the model
// names it estimation::model::ParamSpec).
struct Param {
  std::string name;     // as the model and the fit name it: "k1", "gamma", "cx"
  std::string unit;     // "px", "rad", "DN", "us", "m", "" (dimensionless)
  double lower = -1e9, upper = 1e9;  // valid values, inclusive
  double neutral = 0;   // with every parameter neutral, the effect changes nothing
  double step = 1e-4;   // a good finite-difference step (the generic model test)
  std::optional<double> start;  // a fit's start when not the neutral value
  Default byDefault = Default::kRequired;
  double fallback = 0;  // Default::kValue
  std::string json;     // the JSON key: the name itself, or a shared list's ("coeffs")
  int jsonIndex = -1;   // the place in that list; -1: a number of its own
  std::string meaning;  // one line: docs/effects.md's parameter table and `diagnose --help`

  // Where a fit starts: `start`, else the neutral value.
  double startValue() const { return start.value_or(neutral); }
};

struct EffectSpec {
  std::string name;
  // One line each, as docs/effects.md's tables have them and `diagnose --help` prints them:
  std::string cause;  // the physical cause
  std::string does;   // what it does to the image (for the base model: what it is)
  Scope scope = Scope::kSession;
  Stage stage = Stage::kOptics;
  bool base = false;      // part of the base model (always on)
  bool plugin = false;    // added at run time by a user's plugin
  std::vector<Param> params;

  // The JSON keys of the parameters, in order, each once ("k1", "coeffs").
  std::vector<std::string> jsonKeys() const;
  int paramIndex(const std::string& name) const;  // -1 when absent
};

// The effects, built in (in the order of image formation) and added by plugins.
class Vocabulary {
 public:
  static Vocabulary& instance();
  const std::vector<EffectSpec>& effects() const { return effects_; }
  // nullptr when `name` is not an effect.
  const EffectSpec* find(const std::string& name) const;
  // Adds a plugin's effect; InvalidArgument when the name is taken or a
  // parameter's description is inconsistent (bounds around the neutral value,
  // list indices).
  Status add(EffectSpec spec);
  // Names, sorted by the order of the table: all; the base model's; those
  // beyond it (the candidates' vocabulary).
  std::vector<std::string> names() const;
  std::vector<std::string> baseNames() const;
  std::vector<std::string> beyondBaseNames() const;
  // "response_curve, vignetting, ..." of beyondBaseNames().
  std::string beyondBaseList() const;

 private:
  Vocabulary();
  std::vector<EffectSpec> effects_;
};

// Checks one description (what add() checks).
Status checkSpec(const EffectSpec& spec);

// {"k1": v, "coeffs": [...]}: the values in the effect's JSON form; with
// `suffix` ("_sigma") the keys carry it. Non-finite values are written as null.
nlohmann::ordered_json paramsToJson(const EffectSpec& spec, const std::vector<double>& values,
                                    const std::string& suffix = "");
// The values from their JSON form; `where` names the object in errors
// ("model.yaml: vignetting"). Unknown keys and keys ending in "_sigma" of known
// ones are errors and ignored respectively; a missing key takes its default
// when `defaults` (Default::kValue; a principal point from `principal`), else
// is an error. Values outside the bounds are InvalidArgument naming the key.
struct PrincipalPoint {
  double cx = 0, cy = 0;
};
Expected<std::vector<double>> paramsFromJson(const EffectSpec& spec, const nlohmann::json& j, const std::string& where,
                                             bool defaults = false, std::optional<PrincipalPoint> principal = {});

// A plain-text description for --help: the name, scope, stage, cause and what
// it does, then a line per parameter (JSON key, bounds and unit, neutral
// value, default, meaning). describeAll(): every effect's, in the table's order.
std::string describe(const EffectSpec& spec);
std::string describeAll();

const char* scopeName(Scope s);
const char* stageName(Stage s);

}  // namespace blurmatch::vocab
