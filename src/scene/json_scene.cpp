// JSON scene files (docs/scene-format.md): nlohmann-json's SAX parser builds a small tree that
// keeps the line of every value, then a strict schema walk fills the Scene. Unknown keys, wrong
// types and bad values are errors naming the JSON path and line.
#include "scene/readers.h"

#include "core/sampling.h"
#include "mesh/polygon2d.h"

#include <nlohmann/json.hpp>

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

namespace hrad::detail {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

struct JVal {
  enum class Kind { Null, Bool, Int, Float, String, Array, Object };
  Kind kind = Kind::Null;
  bool boolean = false;
  int64_t integer = 0;
  double number = 0.0;
  std::string string;
  std::string key;          // the member name, for a value inside an object
  std::vector<JVal> items;  // array elements, or object members in file order
  int line = 0;
};

const char *kindName(JVal::Kind k) {
  switch (k) {
    case JVal::Kind::Null:
      return "null";
    case JVal::Kind::Bool:
      return "a boolean";
    case JVal::Kind::Int:
      return "an integer";
    case JVal::Kind::Float:
      return "a number";
    case JVal::Kind::String:
      return "a string";
    case JVal::Kind::Array:
      return "an array";
    case JVal::Kind::Object:
      return "an object";
  }
  return "?";
}

// Line numbers from byte offsets.
class LineIndex {
 public:
  explicit LineIndex(const std::string &text) {
    for (size_t i = 0; i < text.size(); ++i)
      if (text[i] == '\n') newlines_.push_back(i);
  }
  // Line and column of the character at `offset`.
  std::pair<int, int> at(size_t offset) const {
    auto it = std::lower_bound(newlines_.begin(), newlines_.end(), offset);
    size_t line = static_cast<size_t>(it - newlines_.begin());
    size_t lineStart = line == 0 ? 0 : newlines_[line - 1] + 1;
    return {static_cast<int>(line + 1), static_cast<int>(offset - lineStart + 1)};
  }

 private:
  std::vector<size_t> newlines_;
};

// An input iterator for nlohmann's parser that publishes how far it has read, so the SAX
// callbacks know where the token they receive ends.
struct TrackingIterator {
  using iterator_category = std::forward_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char *;
  using reference = const char &;

  const char *p = nullptr;
  const char **cursor = nullptr;

  reference operator*() const { return *p; }
  TrackingIterator &operator++() {
    *cursor = ++p;
    return *this;
  }
  TrackingIterator operator++(int) {
    TrackingIterator old = *this;
    ++*this;
    return old;
  }
  bool operator==(const TrackingIterator &o) const { return p == o.p; }
  bool operator!=(const TrackingIterator &o) const { return p != o.p; }
};

class TreeBuilder {
 public:
  TreeBuilder(const std::string &text, const LineIndex &lines, const char *const *cursor)
      : text_(text), lines_(lines), cursor_(cursor) {}

  JVal root;
  std::string error;
  int errorLine = 0, errorColumn = 0;

  bool null() { return add(JVal::Kind::Null) != nullptr; }
  bool boolean(bool b) {
    JVal *v = add(JVal::Kind::Bool);
    if (v) v->boolean = b;
    return v != nullptr;
  }
  bool number_integer(json::number_integer_t i) {
    JVal *v = add(JVal::Kind::Int);
    if (v) v->integer = i, v->number = static_cast<double>(i);
    return v != nullptr;
  }
  bool number_unsigned(json::number_unsigned_t u) {
    bool fits = u <= static_cast<json::number_unsigned_t>(INT64_MAX);
    JVal *v = add(fits ? JVal::Kind::Int : JVal::Kind::Float);
    if (v) v->integer = fits ? static_cast<int64_t>(u) : 0, v->number = static_cast<double>(u);
    return v != nullptr;
  }
  bool number_float(json::number_float_t d, const json::string_t &) {
    JVal *v = add(JVal::Kind::Float);
    if (v) v->number = d;
    return v != nullptr;
  }
  bool string(json::string_t &s) {
    JVal *v = add(JVal::Kind::String);
    if (v) v->string = std::move(s);
    return v != nullptr;
  }
  bool binary(json::binary_t &) { return fail("binary values are not JSON text"); }
  bool start_object(std::size_t) { return open(JVal::Kind::Object); }
  bool start_array(std::size_t) { return open(JVal::Kind::Array); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }
  bool key(json::string_t &k) {
    keyLine_ = lineHere();
    if (!keys_.back().insert(k).second) return fail("duplicate key " + inQuotes(k));
    key_ = std::move(k);
    return true;
  }
  bool parse_error(std::size_t position, const std::string &,
                   const nlohmann::detail::exception &ex) {
    // "[json.exception.parse_error.101] parse error at line 1, column 2: syntax error ..." ->
    // "syntax error ..."; the place is counted here from the byte position.
    std::string what = ex.what();
    size_t bracket = what.find("] ");
    if (bracket != std::string::npos) what.erase(0, bracket + 2);
    size_t colon = what.find(": ");
    if (what.rfind("parse error", 0) == 0 && colon != std::string::npos) what.erase(0, colon + 2);
    size_t offset = position == 0 ? 0 : std::min(position - 1, text_.size());
    std::tie(errorLine, errorColumn) = lines_.at(offset);
    error = "JSON " + what;
    return false;
  }

 private:
  int lineHere() const {
    size_t read = static_cast<size_t>(*cursor_ - text_.data());
    return lines_.at(read == 0 ? 0 : read - 1).first;
  }
  bool fail(const std::string &message) {
    error = message;
    errorLine = lineHere();
    errorColumn = 0;
    return false;
  }
  JVal *add(JVal::Kind kind) {
    JVal *v;
    if (stack_.empty()) {
      v = &root;
      v->line = lineHere();
    } else {
      JVal *parent = stack_.back();
      parent->items.emplace_back();
      v = &parent->items.back();
      if (parent->kind == JVal::Kind::Object) {
        v->key = std::move(key_);
        v->line = keyLine_;
      } else {
        v->line = lineHere();
      }
    }
    v->kind = kind;
    return v;
  }
  bool open(JVal::Kind kind) {
    if (stack_.size() >= static_cast<size_t>(kMaxJsonDepth))
      return fail("JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    JVal *v = add(kind);
    stack_.push_back(v);
    keys_.emplace_back();
    return true;
  }
  bool close() {
    stack_.pop_back();
    keys_.pop_back();
    return true;
  }

  const std::string &text_;
  const LineIndex &lines_;
  const char *const *cursor_;
  std::vector<JVal *> stack_;
  std::vector<std::set<std::string>> keys_;
  std::string key_;
  int keyLine_ = 0;
};

// The schema walk: typed accessors that throw with the JSON path and line.
class Walker {
 public:
  explicit Walker(std::string file) : file_(std::move(file)) {}

  FileLoc at(const JVal &v) const { return FileLoc{file_, v.line}; }

  [[noreturn]] void fail(const JVal &v, const std::string &path, const std::string &message) const {
    throw Error(at(v), path + ": " + message);
  }
  [[noreturn]] void expected(const JVal &v, const std::string &path, const char *what) const {
    fail(v, path, std::string("expected ") + what + ", got " + kindName(v.kind));
  }
  [[noreturn]] void unknownKey(const JVal &member, const std::string &path,
                               std::initializer_list<const char *> allowed) const {
    std::string list;
    for (const char *a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
    throw Error(at(member), "unknown key " + inQuotes(member.key) + " at " + path + " (expected " +
                                (allowed.size() ? "one of: " + list : std::string("none")) + ")");
  }

  static std::string member(const std::string &path, const std::string &key) {
    std::string k = key.size() > 60 ? key.substr(0, 60) + "..." : key;
    return path.empty() ? k : path + "." + k;
  }

  const JVal &object(const JVal &v, const std::string &path) const {
    if (v.kind != JVal::Kind::Object) expected(v, path, "an object");
    return v;
  }
  double number(const JVal &v, const std::string &path) const {
    if (v.kind != JVal::Kind::Int && v.kind != JVal::Kind::Float) expected(v, path, "a number");
    if (!std::isfinite(v.number)) fail(v, path, "must be a finite number");
    return v.number;
  }
  double positive(const JVal &v, const std::string &path) const {
    double x = number(v, path);
    if (!(x > 0.0)) fail(v, path, "must be > 0, got " + fmtNumber(x));
    return x;
  }
  int integer(const JVal &v, const std::string &path, int64_t lo, int64_t hi) const {
    if (v.kind != JVal::Kind::Int) expected(v, path, "an integer");
    if (v.integer < lo || v.integer > hi)
      fail(v, path,
           "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
               std::to_string(v.integer));
    return static_cast<int>(v.integer);
  }
  const std::string &string(const JVal &v, const std::string &path) const {
    if (v.kind != JVal::Kind::String) expected(v, path, "a string");
    return v.string;
  }
  const std::string &oneOf(const JVal &v, const std::string &path,
                           std::initializer_list<const char *> allowed) const {
    const std::string &s = string(v, path);
    std::string list;
    for (const char *a : allowed) {
      if (s == a) return s;
      list += (list.empty() ? "" : ", ") + std::string(a);
    }
    fail(v, path, "unknown value " + inQuotes(s) + " (expected one of: " + list + ")");
  }
  bool boolean(const JVal &v, const std::string &path) const {
    if (v.kind != JVal::Kind::Bool) expected(v, path, "a boolean (true or false)");
    return v.boolean;
  }
  Vec3 vec3(const JVal &v, const std::string &path) const {
    if (v.kind != JVal::Kind::Array || v.items.size() != 3)
      expected(v, path, "an array of 3 numbers");
    Vec3 r;
    for (int i = 0; i < 3; ++i) r[i] = number(v.items[i], path + "[" + std::to_string(i) + "]");
    return r;
  }
  // A colour: one number (grey) or [r, g, b].
  RGB color(const JVal &v, const std::string &path) const {
    if (v.kind == JVal::Kind::Int || v.kind == JVal::Kind::Float) return RGB(v.number);
    if (v.kind != JVal::Kind::Array || v.items.size() != 3)
      expected(v, path, "a number or an array of 3 numbers [r, g, b]");
    return vec3(v, path);
  }

 private:
  std::string file_;
};

constexpr int kMaxImageSize = 1 << 16;

// ---- light sources other than emitting polygons (docs/lighting.md) ---------------------------

RGB readTransmittance(const Walker &w, const JVal &v, const std::string &path) {
  RGB t = w.color(v, path);
  if (!(std::min({t.r, t.g, t.b}) >= 0.0 && maxComponent(t) <= 1.0))
    w.fail(v, path, "transmittance must be in [0, 1] per channel");
  return t;
}

// A light colour: >= 0 per channel and not black (its luminance sets the photometric scale).
RGB lightColor(const Walker &w, const JVal &v, const std::string &path) {
  RGB c = w.color(v, path);
  if (!(std::min({c.r, c.g, c.b}) >= 0.0 && luminance(c) > 0.0))
    w.fail(v, path, "a light colour must be >= 0 per channel and not black");
  return c;
}

double angleIn(const Walker &w, const JVal &v, const std::string &path, double lo, double hi,
               bool openLo) {
  const double x = w.number(v, path);
  if (!((openLo ? x > lo : x >= lo) && x <= hi))
    w.fail(v, path,
           "must be in " + std::string(openLo ? "(" : "[") + fmtNumber(lo) + ", " + fmtNumber(hi) +
               "] degrees, got " + fmtNumber(x));
  return x;
}

Vec3 direction(const Walker &w, const JVal &v, const std::string &path) {
  const Vec3 d = w.vec3(v, path);
  if (!(glm::length(d) > 0.0)) w.fail(v, path, "a direction must not be zero");
  return glm::normalize(d);
}

// "unit": the length of one scene unit in metres, a number or a name.
double readUnit(const Walker &w, const JVal &v) {
  static const std::pair<const char *, double> kNames[] = {
      {"m", 1.0}, {"cm", 0.01}, {"mm", 0.001}, {"km", 1000.0}, {"in", 0.0254}, {"ft", 0.3048}};
  if (v.kind == JVal::Kind::String) {
    for (const auto &[name, metres] : kNames)
      if (v.string == name) return metres;
    w.oneOf(v, "unit", {"m", "cm", "mm", "km", "in", "ft"});
  }
  return w.positive(v, "unit");
}

// "site": the frame of sky, sun and compass directions, and the ground.
void readSite(Scene &scene, const Walker &w, const JVal &v) {
  const std::string path = "site";
  Vec3 up(0.0, 1.0, 0.0), north(0.0, 0.0, -1.0);
  for (const JVal &f : w.object(v, path).items) {
    const std::string fp = Walker::member(path, f.key);
    if (f.key == "up")
      up = direction(w, f, fp);
    else if (f.key == "north")
      north = direction(w, f, fp);
    else if (f.key == "ground_reflectance") {
      RGB r = w.color(f, fp);
      if (!(std::min({r.r, r.g, r.b}) >= 0.0 && maxComponent(r) < 1.0))
        w.fail(f, fp, "ground reflectance must be in [0, 1) per channel");
      scene.daylight.groundReflectance = r;
    } else
      w.unknownKey(f, fp, {"up", "north", "ground_reflectance"});
  }
  try {
    scene.daylight.frame = light::SkyFrame(up, north);
  } catch (const Error &e) {
    w.fail(v, path, e.message());
  }
}

// "YYYY-MM-DD" and "HH:MM" or "HH:MM:SS[.s]"; ranges are checked by solarPosition.
bool parseDate(const std::string &s, light::CivilTime &t) {
  int n = 0;
  return std::sscanf(s.c_str(), "%4d-%2d-%2d%n", &t.year, &t.month, &t.day, &n) == 3 &&
         static_cast<size_t>(n) == s.size() && s.size() == 10;
}
bool parseClock(const std::string &s, light::CivilTime &t) {
  int n = 0;
  t.second = 0.0;
  if (std::sscanf(s.c_str(), "%2d:%2d%n", &t.hour, &t.minute, &n) != 2 || n != 5) return false;
  if (s.size() == 5) return true;
  if (s[5] != ':') return false;
  const std::string rest = s.substr(6);
  char *end = nullptr;
  t.second = std::strtod(rest.c_str(), &end);
  return !rest.empty() && std::isdigit(static_cast<unsigned char>(rest[0])) && *end == '\0';
}

// The members of "sun" that decide its direction and brightness, once all of them are read.
struct SunKeys {
  const JVal *dir = nullptr, *date = nullptr, *time = nullptr, *illuminance = nullptr;
  std::optional<double> zone, latitude, longitude;
  bool refraction = true;
  const JVal *placeKey = nullptr;  // the last of date, time and place, named if both are given
};

SunKeys readSunKeys(const Walker &w, const JVal &v, const std::string &path, light::Sun &sun) {
  SunKeys k;
  for (const JVal &f : w.object(v, path).items) {
    const std::string fp = Walker::member(path, f.key);
    if (f.key == "direction") {
      k.dir = &f;
    } else if (f.key == "date") {
      k.date = k.placeKey = &f;
    } else if (f.key == "time") {
      k.time = k.placeKey = &f;
    } else if (f.key == "timezone") {
      k.zone = w.number(f, fp);
      k.placeKey = &f;
    } else if (f.key == "latitude") {
      k.latitude = w.number(f, fp);
      k.placeKey = &f;
    } else if (f.key == "longitude") {
      k.longitude = w.number(f, fp);
      k.placeKey = &f;
    } else if (f.key == "refraction") {
      k.refraction = w.boolean(f, fp);
      k.placeKey = &f;
    } else if (f.key == "illuminance" || f.key == "luminance") {
      if (k.illuminance) w.fail(f, fp, "give \"illuminance\" or \"luminance\", not both");
      k.illuminance = &f;
      w.positive(f, fp);
    } else if (f.key == "angular_diameter") {
      sun.angularDiameterDeg = angleIn(w, f, fp, 0.0, 10.0, true);
    } else if (f.key == "color") {
      sun.color = lightColor(w, f, fp);
    } else {
      w.unknownKey(f, fp,
                   {"direction", "date", "time", "timezone", "latitude", "longitude", "refraction",
                    "illuminance", "luminance", "angular_diameter", "color"});
    }
  }
  return k;
}

// The sun's direction in the site's frame from the date, time and place.
Vec3 sunFromDateAndPlace(const Walker &w, const JVal &v, const std::string &path,
                         const SunKeys &k) {
  if (!k.date || !k.time || !k.zone || !k.latitude || !k.longitude)
    w.fail(v, path,
           "give \"direction\", or \"date\", \"time\", \"timezone\", \"latitude\" and "
           "\"longitude\"");
  const JVal *date = k.date, *time = k.time;
  light::CivilTime t;
  t.zoneHours = *k.zone;
  if (!parseDate(w.string(*date, path + ".date"), t))
    w.fail(*date, path + ".date", "expected \"YYYY-MM-DD\", got " + inQuotes(date->string));
  if (!parseClock(w.string(*time, path + ".time"), t))
    w.fail(*time, path + ".time",
           "expected \"HH:MM\" or \"HH:MM:SS\", got " + inQuotes(time->string));
  light::SolarPosition p;
  try {
    p = light::solarPosition(t, *k.latitude, *k.longitude, k.refraction);
  } catch (const Error &e) {
    w.fail(v, path, e.message());
  }
  if (!(p.elevationDeg > 0.0))
    w.fail(*time, path + ".time",
           "the sun is below the horizon on " + date->string + " at " + time->string + " (UTC" +
               (*k.zone < 0.0 ? "" : "+") + fmtNumber(*k.zone) + ") at latitude " +
               fmtNumber(*k.latitude) + ", longitude " + fmtNumber(*k.longitude) + ": elevation " +
               fmtNumber(std::round(p.elevationDeg * 100.0) / 100.0) + " deg");
  return light::localDirection(p.azimuthDeg, p.elevationDeg);
}

void readSun(Scene &scene, const Walker &w, const JVal &v) {
  const std::string path = "sun";
  light::Sun sun;
  const SunKeys k = readSunKeys(w, v, path, sun);
  if (!k.illuminance)
    w.fail(v, path,
           "missing \"illuminance\" (lux on a plane facing the sun, e.g. 100000) or \"luminance\" "
           "(cd/m^2 of its disc)");
  // a uniform disc of luminance L gives E_n = L pi sin^2 r (light/sky.h)
  const double sinR = std::sin(sun.angularRadius());
  sun.normalIlluminance = k.illuminance->key == "illuminance"
                              ? k.illuminance->number
                              : k.illuminance->number * kPi * sinR * sinR;
  const light::SkyFrame &frame = scene.daylight.frame;
  if (k.dir && k.placeKey)
    w.fail(*k.placeKey, Walker::member(path, k.placeKey->key),
           "give either \"direction\" or the date, time and place, not both");
  if (k.dir) {
    sun.direction = frame.toLocal(direction(w, *k.dir, path + ".direction"));
    if (!(sun.direction.z > 0.0))
      w.fail(*k.dir, path + ".direction",
             "the sun is below the horizon (elevation " +
                 fmtNumber(std::asin(std::clamp(sun.direction.z, -1.0, 1.0)) * 180.0 / kPi) +
                 " deg in the site's frame)");
  } else {
    sun.direction = sunFromDateAndPlace(w, v, path, k);
  }
  scene.daylight.sun = sun;
}

void readSky(Scene &scene, const Walker &w, const JVal &v, const fs::path &dir) {
  const std::string path = "sky";
  const JVal *type = nullptr, *file = nullptr, *rotation = nullptr;
  std::optional<double> zenith, horizontal;
  const JVal *scaleKey = nullptr, *colorKey = nullptr;
  RGB color(1.0);
  for (const JVal &f : w.object(v, path).items) {
    const std::string fp = Walker::member(path, f.key);
    if (f.key == "type") {
      type = &f;
      w.oneOf(f, fp, {"uniform", "overcast", "clear", "environment"});
    } else if (f.key == "zenith_luminance") {
      zenith = w.positive(f, fp);
      scaleKey = &f;
    } else if (f.key == "horizontal_illuminance") {
      horizontal = w.positive(f, fp);
      scaleKey = &f;
    } else if (f.key == "color") {
      color = lightColor(w, f, fp);
      colorKey = &f;
    } else if (f.key == "file") {
      file = &f;
      w.string(f, fp);
    } else if (f.key == "rotation") {
      rotation = &f;
      w.number(f, fp);
    } else {
      w.unknownKey(
          f, fp,
          {"type", "zenith_luminance", "horizontal_illuminance", "color", "file", "rotation"});
    }
  }
  if (!type)
    w.fail(v, path, "missing \"type\" (\"uniform\", \"overcast\", \"clear\" or \"environment\")");
  const std::string &kind = type->string;
  if (zenith && horizontal)
    w.fail(*scaleKey, Walker::member(path, scaleKey->key),
           "give \"zenith_luminance\" or \"horizontal_illuminance\", not both");
  if (kind == "environment") {
    if (!file) w.fail(v, path, "an environment sky needs \"file\" (a latitude-longitude .exr)");
    if (colorKey)
      w.fail(*colorKey, path + ".color", "an environment map has its own colours: no \"color\"");
    fs::path p = (dir / file->string).lexically_normal();
    std::string ext = p.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (ext != ".exr")
      w.fail(*file, path + ".file",
             "an environment map is an .exr file, got " + inQuotes(file->string));
    std::error_code ec;
    if (!fs::is_regular_file(p, ec))
      w.fail(*file, path + ".file",
             "cannot open " + inQuotes(p.string(), 200) + ": " + systemError(ENOENT));
    EnvironmentMapSettings env{p.string(), rotation ? rotation->number : 0.0, zenith, horizontal,
                               w.at(v)};
    scene.environmentMap = env;
    return;
  }
  if (file) w.fail(*file, path + ".file", "\"file\" is only for \"type\": \"environment\"");
  if (rotation)
    w.fail(*rotation, path + ".rotation", "\"rotation\" is only for \"type\": \"environment\"");
  if (!zenith && !horizontal)
    w.fail(v, path, "give \"zenith_luminance\" (cd/m^2) or \"horizontal_illuminance\" (lux)");
  std::shared_ptr<light::Sky> sky;
  if (kind == "uniform") {
    sky = std::make_shared<light::UniformSky>(color);
  } else if (kind == "overcast") {
    sky = std::make_shared<light::OvercastSky>(color);
  } else {
    if (!scene.daylight.sun)
      w.fail(*type, path + ".type", "a clear sky needs the sun's position: add \"sun\"");
    sky = std::make_shared<light::CieSky>(light::CieSky::kClearType12,
                                          scene.daylight.sun->direction, color);
  }
  if (zenith) sky->setZenithLuminance(*zenith);
  if (horizontal) sky->setHorizontalIlluminance(*horizontal);
  scene.daylight.sky = sky;
}

// An "aim": a scene direction, or {"tilt": t, "azimuth": a}: tilted t degrees from straight down
// toward the compass direction a (clockwise from north, in the site's frame).
Vec3 readAim(const Scene &scene, const Walker &w, const JVal &v, const std::string &path) {
  if (v.kind == JVal::Kind::Array) return direction(w, v, path);
  if (v.kind != JVal::Kind::Object)
    w.expected(v, path, "a direction [x, y, z] or {\"tilt\": degrees, \"azimuth\": degrees}");
  double tilt = 0.0, azimuth = 0.0;
  for (const JVal &f : v.items) {
    const std::string fp = Walker::member(path, f.key);
    if (f.key == "tilt")
      tilt = angleIn(w, f, fp, 0.0, 180.0, false);
    else if (f.key == "azimuth")
      azimuth = w.number(f, fp);
    else
      w.unknownKey(f, fp, {"tilt", "azimuth"});
  }
  const light::SkyFrame &frame = scene.daylight.frame;
  const double t = tilt * kPi / 180.0;
  return std::cos(t) * -frame.up() +
         std::sin(t) * frame.toScene(light::localDirection(azimuth, 0.0));
}

// A luminous opening: a polygon of at least 3 points with an area, planar within the patches'
// tolerance.
void readOpening(const Walker &w, const JVal &f, const std::string &fp, light::Luminaire &lum) {
  if (f.kind != JVal::Kind::Array || f.items.size() < 3)
    w.expected(f, fp, "an array of at least 3 points [x, y, z]");
  Vec3 newell(0.0);
  for (size_t k = 0; k < f.items.size(); ++k)
    lum.opening.push_back(w.vec3(f.items[k], fp + "[" + std::to_string(k) + "]"));
  for (size_t k = 0; k < lum.opening.size(); ++k)
    newell += glm::cross(lum.opening[k], lum.opening[(k + 1) % lum.opening.size()]);
  if (!(glm::length(newell) > 0.0)) w.fail(f, fp, "the opening polygon has no area");
  // planar within the patches' tolerance, relative to its extent
  Bounds3 box;
  Vec3 centroid(0.0);
  for (const Vec3 &q : lum.opening) box.extend(q), centroid += q;
  centroid /= static_cast<double>(lum.opening.size());
  const Vec3 normal = glm::normalize(newell);
  double off = 0.0;
  for (const Vec3 &q : lum.opening) off = std::max(off, std::abs(glm::dot(q - centroid, normal)));
  if (off > kNonPlanarRel * box.extent())
    w.fail(f, fp,
           "the opening polygon is not planar (a vertex is " + fmtNumber(off) + " off its plane)");
  Vec3 t, b;
  basisAround(normal, t, b);
  mesh::Ring ring;
  for (const Vec3 &q : lum.opening)
    ring.push_back(Vec2(glm::dot(q - centroid, t), glm::dot(q - centroid, b)));
  if (!mesh::isSimple(ring)) w.fail(f, fp, "the opening polygon crosses or touches itself");
}

// The members of one luminaire that decide its photometry, once all of them are read.
struct LuminaireKeys {
  const JVal *file = nullptr, *type = nullptr, *position = nullptr, *amount = nullptr;
  const JVal *cone = nullptr, *falloff = nullptr;
  Vec3 aim, c0{0.0};
  double spin = 0.0;
};

LuminaireKeys readLuminaireKeys(const Scene &scene, const Walker &w, const JVal &item,
                                const std::string &lp, light::Luminaire &lum) {
  LuminaireKeys k;
  k.aim = -scene.daylight.frame.up();
  for (const JVal &f : w.object(item, lp).items) {
    const std::string fp = Walker::member(lp, f.key);
    if (f.key == "file") {
      k.file = &f;
      if (w.string(f, fp).empty()) w.fail(f, fp, "empty file name");
    } else if (f.key == "type") {
      k.type = &f;
      w.oneOf(f, fp, {"point", "spot"});
    } else if (f.key == "position") {
      k.position = &f;
      lum.position = w.vec3(f, fp);
    } else if (f.key == "aim") {
      k.aim = readAim(scene, w, f, fp);
    } else if (f.key == "c0") {
      k.c0 = direction(w, f, fp);
    } else if (f.key == "spin") {
      k.spin = w.number(f, fp);
    } else if (f.key == "multiplier") {
      lum.multiplier = w.positive(f, fp);
    } else if (f.key == "color") {
      lum.color = lightColor(w, f, fp);
    } else if (f.key == "opening") {
      readOpening(w, f, fp, lum);
    } else if (f.key == "intensity" || f.key == "flux") {
      if (k.amount) w.fail(f, fp, "give \"intensity\" (cd) or \"flux\" (lm), not both");
      k.amount = &f;
      if (!(w.number(f, fp) >= 0.0)) w.fail(f, fp, "must be >= 0");
    } else if (f.key == "cone") {
      k.cone = &f;
      angleIn(w, f, fp, 0.0, 180.0, true);
    } else if (f.key == "falloff") {
      k.falloff = &f;
      angleIn(w, f, fp, 0.0, 180.0, false);
    } else {
      w.unknownKey(f, fp,
                   {"file", "type", "position", "aim", "c0", "spin", "multiplier", "color",
                    "opening", "intensity", "flux", "cone", "falloff"});
    }
  }
  return k;
}

// The photometry of a luminaire given by an .ies or .ldt file.
void readPhotometryFile(const Scene &scene, const Walker &w, const LuminaireKeys &keys,
                        const std::string &lp, const fs::path &dir, light::Luminaire &lum) {
  for (const JVal *k : {keys.amount, keys.cone, keys.falloff})
    if (k)
      w.fail(*k, Walker::member(lp, k->key),
             "\"" + k->key + "\" is for idealised luminaires; a file gives its own photometry");
  fs::path p = (dir / keys.file->string).lexically_normal();
  std::error_code ec;
  if (!fs::is_regular_file(p, ec))
    w.fail(*keys.file, lp + ".file",
           "cannot open " + inQuotes(p.string(), 200) + ": " + systemError(ENOENT));
  auto data =
      std::make_shared<const light::PhotometricData>(light::readPhotometricFile(p.string()));
  lum.name = p.string();
  lum.distribution = data->distribution;
  if (data->tilt) {
    // the lamp tilts with the luminaire: the angle between its aim and straight down
    const double cosTilt =
        std::clamp(glm::dot(lum.frame.aim(), -scene.daylight.frame.up()), -1.0, 1.0);
    lum.multiplier *= data->tilt->factor(std::acos(cosTilt) * 180.0 / kPi);
  }
  lum.photometry = std::move(data);
}

// The distribution of an idealised luminaire: a point or a spot of a given intensity or flux.
void idealisedDistribution(const Walker &w, const JVal &item, const LuminaireKeys &keys,
                           const std::string &lp, light::Luminaire &lum) {
  const JVal *type = keys.type, *amount = keys.amount, *cone = keys.cone, *falloff = keys.falloff;
  lum.name = type->string;
  if (!amount) w.fail(item, lp, "a " + type->string + " needs \"intensity\" (cd) or \"flux\" (lm)");
  const bool isFlux = amount->key == "flux";
  if (type->string == "point") {
    for (const JVal *k : {cone, falloff})
      if (k)
        w.fail(*k, Walker::member(lp, k->key), "\"" + k->key + "\" is only for \"type\": \"spot\"");
    lum.distribution = std::make_shared<light::IsotropicDistribution>(
        isFlux ? light::IsotropicDistribution::fromFlux(amount->number)
               : light::IsotropicDistribution(amount->number));
  } else {
    if (!cone) w.fail(item, lp, "a spot needs \"cone\" (degrees from its axis to where it ends)");
    const double falloffDeg = falloff ? falloff->number : 0.0;
    if (falloffDeg > cone->number)
      w.fail(*falloff, lp + ".falloff",
             "the falloff must not exceed the cone (" + fmtNumber(cone->number) + " degrees)");
    lum.distribution = std::make_shared<light::SpotDistribution>(
        isFlux ? light::SpotDistribution::fromFlux(amount->number, cone->number, falloffDeg)
               : light::SpotDistribution(amount->number, cone->number, falloffDeg));
  }
}

light::Luminaire readLuminaire(const Scene &scene, const Walker &w, const JVal &item,
                               const std::string &lp, const fs::path &dir) {
  light::Luminaire lum;
  const LuminaireKeys keys = readLuminaireKeys(scene, w, item, lp, lum);
  if (!keys.position) w.fail(item, lp, "missing \"position\" [x, y, z]");
  if (!keys.file == !keys.type)
    w.fail(item, lp,
           "give either \"file\" (an .ies or .ldt file) or \"type\" (\"point\" or \"spot\")");
  try {
    lum.frame = light::makeLuminaireFrame(keys.aim, keys.c0, keys.spin);
  } catch (const Error &e) {
    w.fail(item, lp, e.message());
  }
  if (keys.file)
    readPhotometryFile(scene, w, keys, lp, dir, lum);
  else
    idealisedDistribution(w, item, keys, lp, lum);
  return lum;
}

void readLuminaires(Scene &scene, const Walker &w, const JVal &v, const fs::path &dir) {
  const std::string path = "luminaires";
  if (v.kind != JVal::Kind::Array) w.expected(v, path, "an array of luminaires");
  for (size_t i = 0; i < v.items.size(); ++i)
    scene.luminaires.push_back(
        readLuminaire(scene, w, v.items[i], path + "[" + std::to_string(i) + "]", dir));
}

void readMaterials(Loader &loader, const Walker &w, const JVal &v) {
  const std::string path = "materials";
  for (const JVal &m : w.object(v, path).items) {
    const std::string mp = Walker::member(path, m.key);
    if (m.key.empty()) w.fail(m, mp, "a material needs a non-empty name");
    MaterialOverride o;
    o.name = m.key;
    o.loc = w.at(m);
    for (const JVal &f : w.object(m, mp).items) {
      const std::string fp = Walker::member(mp, f.key);
      if (f.key == "reflectance") {
        RGB r = w.color(f, fp);
        checkReflectance(loader, r, o.name, w.at(f));
        o.reflectance = r;
      } else if (f.key == "emission") {
        RGB e = w.color(f, fp);
        if (std::min({e.r, e.g, e.b}) < 0.0) w.fail(f, fp, "emission must be >= 0");
        o.emission = e;
      } else if (f.key == "two_sided") {
        o.twoSided = w.boolean(f, fp);
      } else if (f.key == "transmittance") {
        o.transmittance = readTransmittance(w, f, fp);
      } else {
        w.unknownKey(f, fp, {"reflectance", "emission", "two_sided", "transmittance"});
      }
    }
    loader.overrides.push_back(std::move(o));
  }
}

// "light_groups": {"NAME": ["material" | "luminaire N" | "sun" | "sky", ...], ...}, resolved
// against the materials and lights later
// (Loader::resolveLightGroups).
void readLightGroups(Loader &loader, const Walker &w, const JVal &v) {
  const std::string path = "light_groups";
  for (const JVal &g : w.object(v, path).items) {
    const std::string gp = Walker::member(path, g.key);
    if (g.key.empty()) w.fail(g, gp, "a light group needs a non-empty name");
    if (g.kind != JVal::Kind::Array || g.items.empty())
      w.expected(g, gp,
                 "a non-empty array of names of emitting materials, luminaires (\"luminaire N\"), "
                 "\"sun\" or \"sky\"");
    LightGroupEntry entry;
    entry.name = g.key;
    entry.loc = w.at(g);
    for (size_t i = 0; i < g.items.size(); ++i)
      entry.materials.emplace_back(w.string(g.items[i], gp + "[" + std::to_string(i) + "]"),
                                   w.at(g.items[i]));
    loader.lightGroups.push_back(std::move(entry));
  }
}

void readCameras(Scene &scene, const Walker &w, const JVal &v) {
  const std::string path = "cameras";
  for (const JVal &c : w.object(v, path).items) {
    const std::string cp = Walker::member(path, c.key);
    if (c.key.empty()) w.fail(c, cp, "a camera needs a non-empty name");
    Camera cam;
    cam.name = c.key;
    cam.loc = w.at(c);
    bool hasEye = false, hasTarget = false;
    for (const JVal &f : w.object(c, cp).items) {
      const std::string fp = Walker::member(cp, f.key);
      if (f.key == "eye") {
        cam.eye = w.vec3(f, fp);
        hasEye = true;
      } else if (f.key == "target") {
        cam.target = w.vec3(f, fp);
        hasTarget = true;
      } else if (f.key == "up") {
        cam.up = w.vec3(f, fp);
      } else if (f.key == "fov") {
        cam.vfovDeg = w.number(f, fp);
        if (!(cam.vfovDeg > 0.0 && cam.vfovDeg < 180.0))
          w.fail(f, fp, "vertical field of view must be in (0, 180) degrees");
      } else if (f.key == "width") {
        cam.width = w.integer(f, fp, 1, kMaxImageSize);
      } else if (f.key == "height") {
        cam.height = w.integer(f, fp, 1, kMaxImageSize);
      } else {
        w.unknownKey(f, fp, {"eye", "target", "up", "fov", "width", "height"});
      }
    }
    if (!hasEye || !hasTarget) w.fail(c, cp, "a camera needs \"eye\" and \"target\"");
    Vec3 dir = cam.target - cam.eye;
    if (!(glm::length(dir) > 0.0)) w.fail(c, cp, "\"eye\" and \"target\" are the same point");
    if (!(glm::length(glm::cross(glm::normalize(dir), cam.up)) > 1e-9))
      w.fail(c, cp, "\"up\" is zero or parallel to the viewing direction");
    scene.cameras.push_back(std::move(cam));
  }
}

void readSolver(Scene &scene, const Walker &w, const JVal &v) {
  const std::string path = "solver";
  SolverSettings &s = scene.solver;
  for (const JVal &f : w.object(v, path).items) {
    const std::string fp = Walker::member(path, f.key);
    if (f.key == "eps")
      s.eps = w.positive(f, fp);
    else if (f.key == "min_area")
      s.minArea = w.positive(f, fp);
    else if (f.key == "oracle")
      s.oracle = w.oneOf(f, fp, {"error", "bfa"});
    else if (f.key == "quality")
      s.quality = w.oneOf(f, fp, {"draft", "medium", "high", "ultra"});
    else if (f.key == "visibility_samples")
      s.visibilitySamples = w.integer(f, fp, 1, 256);
    else if (f.key == "tolerance")
      s.tolerance = w.positive(f, fp);
    else
      w.unknownKey(f, fp,
                   {"eps", "min_area", "oracle", "quality", "visibility_samples", "tolerance"});
  }
}

void readRender(Scene &scene, const Walker &w, const JVal &v) {
  const std::string path = "render";
  RenderSettings &r = scene.render;
  for (const JVal &f : w.object(v, path).items) {
    const std::string fp = Walker::member(path, f.key);
    if (f.key == "camera") {
      r.camera = w.string(f, fp);
      // (an empty name asks findCamera for the default camera, the one named here: test it first)
      if (r.camera->empty() || !scene.findCamera(*r.camera))
        w.fail(f, fp, "no camera named " + inQuotes(*r.camera) + " in \"cameras\"");
    } else if (f.key == "width")
      r.width = w.integer(f, fp, 1, kMaxImageSize);
    else if (f.key == "height")
      r.height = w.integer(f, fp, 1, kMaxImageSize);
    else if (f.key == "spp")
      r.spp = w.integer(f, fp, 1, 65536);
    else if (f.key == "mode")
      r.mode = w.oneOf(f, fp, {"flat", "smooth", "gather"});
    else if (f.key == "exposure")
      r.exposure = w.number(f, fp);
    else
      w.unknownKey(f, fp, {"camera", "width", "height", "spp", "mode", "exposure"});
  }
}

struct GeometryItem {
  std::string file;
  Transform transform;
};

std::vector<GeometryItem> readGeometry(const Walker &w, const JVal &v, const fs::path &dir) {
  const std::string path = "geometry";
  if (v.kind != JVal::Kind::Array) w.expected(v, path, "an array of {\"file\": ...} objects");
  if (v.items.empty()) w.fail(v, path, "no geometry files listed");
  std::vector<GeometryItem> out;
  for (size_t i = 0; i < v.items.size(); ++i) {
    const JVal &g = v.items[i];
    const std::string gp = path + "[" + std::to_string(i) + "]";
    GeometryItem item;
    const JVal *file = nullptr;
    for (const JVal &f : w.object(g, gp).items) {
      const std::string fp = Walker::member(gp, f.key);
      if (f.key == "file") {
        file = &f;
        item.file = w.string(f, fp);
      } else if (f.key == "transform") {
        for (const JVal &t : w.object(f, fp).items) {
          const std::string tp = Walker::member(fp, t.key);
          if (t.key == "scale") {
            item.transform.scale =
                t.kind == JVal::Kind::Array ? w.vec3(t, tp) : Vec3(w.number(t, tp));
            const Vec3 &s = item.transform.scale;
            if (s.x == 0.0 || s.y == 0.0 || s.z == 0.0) w.fail(t, tp, "scale must not be 0");
          } else if (t.key == "translate") {
            item.transform.translate = w.vec3(t, tp);
          } else {
            w.unknownKey(t, tp, {"scale", "translate"});
          }
        }
      } else {
        w.unknownKey(f, fp, {"file", "transform"});
      }
    }
    if (!file) w.fail(g, gp, "missing \"file\" (an OBJ or glTF file, relative to the scene file)");
    if (item.file.empty()) w.fail(*file, gp + ".file", "empty file name");
    fs::path p = (dir / item.file).lexically_normal();
    std::string ext = p.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (ext != ".obj" && ext != ".gltf" && ext != ".glb")
      w.fail(*file, gp + ".file",
             "geometry is an .obj, .gltf or .glb file, got " + inQuotes(item.file));
    std::error_code ec;
    if (!fs::is_regular_file(p, ec))
      w.fail(*file, gp + ".file",
             "cannot open " + inQuotes(p.string(), 200) + ": " +
                 (fs::exists(p, ec) ? std::string("not a regular file") : systemError(ENOENT)));
    item.file = p.string();
    out.push_back(std::move(item));
  }
  return out;
}

JVal parseJson(const std::string &path, const std::string &text) {
  LineIndex lines(text);
  const char *cursor = text.data();
  TreeBuilder builder(text, lines, &cursor);
  TrackingIterator first{text.data(), &cursor}, last{text.data() + text.size(), &cursor};
  bool ok = json::sax_parse(first, last, &builder, json::input_format_t::json, true, true);
  if (!ok || !builder.error.empty())
    throw Error(FileLoc{path, builder.errorLine, builder.errorColumn},
                builder.error.empty() ? "JSON parse error" : builder.error);
  return std::move(builder.root);
}

std::string readJsonText(const std::string &path) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st))
    throw Error(FileLoc{path}, "cannot open scene file: " + systemError(ENOENT));
  if (!fs::is_regular_file(st))
    throw Error(FileLoc{path}, "cannot open scene file: not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw Error(FileLoc{path}, "cannot open scene file: " + systemError(errno ? errno : EACCES));
  std::string text;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    text.append(buf, static_cast<size_t>(in.gcount()));
    if (text.size() > kMaxJsonBytes)
      throw Error(FileLoc{path},
                  "JSON scene file larger than " + std::to_string(kMaxJsonBytes >> 20) + " MiB");
  }
  return text;
}

// The top-level members of a scene file, null where absent.
struct TopLevel {
  const JVal *version = nullptr, *geometry = nullptr, *materials = nullptr, *cameras = nullptr,
             *solver = nullptr, *render = nullptr;
  const JVal *site = nullptr, *sky = nullptr, *sun = nullptr, *luminaires = nullptr;
  const JVal *unit = nullptr, *lightGroups = nullptr;
};

TopLevel topLevelMembers(const Walker &w, const JVal &root) {
  w.object(root, "(top level)");
  TopLevel top;
  for (const JVal &m : root.items) {
    if (m.key == "hrad_scene")
      top.version = &m;
    else if (m.key == "geometry")
      top.geometry = &m;
    else if (m.key == "materials")
      top.materials = &m;
    else if (m.key == "cameras")
      top.cameras = &m;
    else if (m.key == "solver")
      top.solver = &m;
    else if (m.key == "render")
      top.render = &m;
    else if (m.key == "site")
      top.site = &m;
    else if (m.key == "sky")
      top.sky = &m;
    else if (m.key == "sun")
      top.sun = &m;
    else if (m.key == "luminaires")
      top.luminaires = &m;
    else if (m.key == "unit")
      top.unit = &m;
    else if (m.key == "light_groups")
      top.lightGroups = &m;
    else
      w.unknownKey(m, "(top level)",
                   {"hrad_scene", "geometry", "materials", "cameras", "solver", "render", "site",
                    "sky", "sun", "luminaires", "unit", "light_groups"});
  }
  return top;
}

void checkVersionAndGeometry(const Walker &w, const std::string &path, const JVal &root,
                             const TopLevel &top) {
  if (!top.version)
    throw Error(FileLoc{path, root.line}, "not an hrad scene file: missing \"hrad_scene\": 1");
  const JVal &version = *top.version;
  if (version.kind != JVal::Kind::Int) w.expected(version, "hrad_scene", "the integer 1");
  if (version.integer != 1)
    w.fail(
        version, "hrad_scene",
        "unsupported version " + std::to_string(version.integer) + " (this hrad reads version 1)");
  if (!top.geometry)
    throw Error(FileLoc{path, root.line}, "missing \"geometry\": [{\"file\": \"model.obj\"}]");
}

// Reads the OBJ and glTF files of the geometry list and places their instances.
void placeGeometry(Loader &loader, const std::vector<GeometryItem> &items) {
  // A file listed several times is read once: each later listing places another copy
  std::vector<std::pair<uint64_t, uint64_t>> ids(items.size());
  std::map<std::pair<uint64_t, uint64_t>, size_t> lastUse;
  for (size_t i = 0; i < items.size(); ++i) {
    struct stat info {};
    ids[i] = ::stat(items[i].file.c_str(), &info) == 0
                 ? std::pair<uint64_t, uint64_t>(uint64_t(info.st_dev), uint64_t(info.st_ino))
                 : std::pair<uint64_t, uint64_t>(~uint64_t(0), i);  // parseObj reports it
    lastUse[ids[i]] = i;
  }
  std::map<std::pair<uint64_t, uint64_t>, ObjModel> models;
  std::map<std::pair<uint64_t, uint64_t>, GltfModel> gltfModels;
  for (size_t i = 0; i < items.size(); ++i) {
    const GeometryItem &item = items[i];
    loader.scene.inputFiles.push_back(item.file);
    std::string ext = fs::path(item.file).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return std::tolower(c); });
    if (ext == ".gltf" || ext == ".glb") {
      // its cameras come once, with the first listing's placement; its lights with each copy
      auto it = gltfModels.find(ids[i]);
      const bool first = it == gltfModels.end();
      if (first) it = gltfModels.emplace(ids[i], parseGltf(loader, item.file)).first;
      addGltfInstance(loader, it->second, item.file, item.transform, first);
      if (lastUse[ids[i]] == i) gltfModels.erase(it);
      continue;
    }
    auto it = models.find(ids[i]);
    if (it == models.end()) it = models.emplace(ids[i], parseObj(loader, item.file)).first;
    if (lastUse[ids[i]] != i) {
      addObjInstance(loader, it->second, item.file, item.transform);
      continue;
    }
    addObjInstance(loader, std::move(it->second), item.file, item.transform);  // its last copy
    models.erase(it);
  }
}

}  // namespace

void readJsonScene(Loader &loader, const std::string &path) {
  const std::string text = readJsonText(path);
  const JVal root = parseJson(path, text);
  const Walker w(path);
  const TopLevel top = topLevelMembers(w, root);
  checkVersionAndGeometry(w, path, root, top);

  if (top.materials) readMaterials(loader, w, *top.materials);
  if (top.lightGroups) readLightGroups(loader, w, *top.lightGroups);
  if (top.cameras) readCameras(loader.scene, w, *top.cameras);
  if (top.solver) readSolver(loader.scene, w, *top.solver);
  if (top.render) readRender(loader.scene, w, *top.render);
  if (top.unit) loader.scene.metresPerUnit = readUnit(w, *top.unit);
  const fs::path dir = fs::path(path).parent_path();
  if (top.site) readSite(loader.scene, w, *top.site);
  if (top.sun) readSun(loader.scene, w, *top.sun);
  if (top.sky) readSky(loader.scene, w, *top.sky, dir);
  if (top.luminaires) readLuminaires(loader.scene, w, *top.luminaires, dir);
  placeGeometry(loader, readGeometry(w, *top.geometry, fs::path(path).parent_path()));
}

}  // namespace hrad::detail
