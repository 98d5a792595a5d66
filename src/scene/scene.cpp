// loadScene: dispatch on the file type, shared loader state, final checks; Scene's queries.
#include "scene/scene.h"
#include "scene/readers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <new>
#include <stdexcept>
#include <unordered_set>

namespace hrad {
namespace detail {

std::string inQuotes(std::string_view text, size_t max) {
  std::string s = "'";
  for (size_t i = 0; i < text.size() && i < max; ++i) {
    unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      s += buf;
    } else {
      s += static_cast<char>(c);
    }
  }
  if (text.size() > max) s += "...";
  return s + "'";
}

std::string fmtNumber(double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", value);
  return buf;
}

std::string systemError(int err) {
  return std::strerror(err);
}

void Loader::diagnose(Severity severity, const std::string &code, const std::string &message,
                      const FileLoc &loc, const std::string &object, int64_t face, double value) {
  if (++codeCount_[code] > kMaxDiagnosticsPerCode) return;
  Diagnostic d;
  d.severity = severity;
  d.code = code;
  d.message = message;
  d.loc = loc;
  d.object = object;
  d.face = face;
  d.value = value;
  scene.diagnostics.push_back(std::move(d));
}

void Loader::finishDiagnostics() {
  for (const auto &[code, count] : codeCount_) {
    if (count <= kMaxDiagnosticsPerCode) continue;
    size_t omitted = count - kMaxDiagnosticsPerCode;
    Diagnostic d;
    d.severity = Severity::Info;
    d.code = "diagnostics-truncated";
    d.message = std::to_string(omitted) + " more '" + code + "' findings were not listed (" +
                std::to_string(count) + " in all)";
    d.loc = FileLoc{scene.path};
    d.value = static_cast<double>(omitted);
    scene.diagnostics.push_back(std::move(d));
  }
}

uint32_t Loader::objectId(const std::string &name) {
  auto it = objectIndex_.find(name);
  if (it != objectIndex_.end()) return it->second;
  auto id = static_cast<uint32_t>(scene.objects.size());
  scene.objects.push_back(name);
  objectIndex_.emplace(name, id);
  return id;
}

uint32_t Loader::addMaterial(Material material) {
  auto it = materialIndex_.find(material.name);
  if (it != materialIndex_.end()) {
    const Material &first = scene.materials[it->second];
    warn("duplicate-material",
         "material " + inQuotes(material.name) + " is defined again; the first definition (" +
             first.loc.str() + ") is kept",
         material.loc);
    return it->second;
  }
  auto id = static_cast<uint32_t>(scene.materials.size());
  materialIndex_.emplace(material.name, id);
  scene.materials.push_back(std::move(material));
  return id;
}

std::optional<uint32_t> Loader::findMaterial(const std::string &name) {
  auto it = materialIndex_.find(name);
  if (it != materialIndex_.end()) return it->second;
  for (const MaterialOverride &o : overrides) {
    if (o.name != name) continue;
    Material m;
    m.name = name;
    m.reflectance = RGB(0.5);
    m.loc = o.loc;
    return addMaterial(std::move(m));  // its fields are set by applyOverrides
  }
  return std::nullopt;
}

uint32_t Loader::defaultMaterial() {
  if (defaultMaterial_ != kInvalidId) return defaultMaterial_;
  Material m;
  m.name = "(default)";
  m.reflectance = RGB(0.5);
  defaultMaterial_ = static_cast<uint32_t>(scene.materials.size());
  scene.materials.push_back(std::move(m));
  return defaultMaterial_;
}

std::string Loader::materialNames(size_t max) const {
  std::string s;
  size_t n = 0;
  for (const Material &m : scene.materials) {
    if (static_cast<uint32_t>(&m - scene.materials.data()) == defaultMaterial_) continue;
    if (n == max) {
      s += ", ...";
      break;
    }
    s += (n++ ? ", " : "") + inQuotes(m.name, 40);
  }
  return s;
}

void Loader::applyOverrides() {
  for (const MaterialOverride &o : overrides) {
    auto it = materialIndex_.find(o.name);
    if (it == materialIndex_.end()) {
      diagnose(Severity::Warning, "unused-material",
               "material " + inQuotes(o.name) +
                   " of the scene file matches no MTL material and no usemtl; it is unused",
               o.loc, o.name);
      continue;
    }
    Material &m = scene.materials[it->second];
    if (o.reflectance) m.reflectance = *o.reflectance;
    if (o.emission) m.emission = *o.emission;
    if (o.twoSided) m.twoSided = *o.twoSided;
    if (o.transmittance) {
      applyTransmittance(m, *o.transmittance, o.loc);
    } else if (o.reflectance && maxComponent(m.reflectance + m.transmittance) > 1.0) {
      // The MTL's dissolve made it glass (d, Tr, Tf): the new reflectance must leave room
      const RGB sum = m.reflectance + m.transmittance;
      throw Error(o.loc, "material " + inQuotes(m.name) +
                             ": the reflectance given here and the "
                             "transmittance its MTL definition (" +
                             m.loc.str() + ") gives by 'd' / 'Tr' and 'Tf' add up to (" +
                             fmtNumber(sum.r) + ", " + fmtNumber(sum.g) + ", " + fmtNumber(sum.b) +
                             "), more than 1: give a \"transmittance\" too");
    }
  }
}

void Loader::resolveLightGroups() {
  std::vector<uint8_t> used(scene.materials.size(), 0);
  for (const Patch &p : scene.patches)
    if (scene.materialOf(p).isEmitter()) used[p.material] = 1;
  std::vector<uint32_t> groupOf(scene.materials.size(), kInvalidId);
  std::vector<uint32_t> luminaireGroup(scene.luminaires.size(), kInvalidId);
  uint32_t sunGroup = kInvalidId, skyGroup = kInvalidId;
  const bool hasSun = bool(scene.daylight.sun), hasSky = scene.hasSkyLight();
  // The names a group may list besides materials
  auto lightNames = [&] {
    std::string s;
    for (size_t i = 0; i < scene.luminaires.size(); ++i)
      s += (s.empty() ? "" : ", ") + inQuotes(Scene::luminaireGroupName(i));
    if (hasSun) s += (s.empty() ? "" : ", ") + inQuotes(Scene::kSunGroup);
    if (hasSky) s += (s.empty() ? "" : ", ") + inQuotes(Scene::kSkyGroup);
    return s.empty() ? std::string("none") : s;
  };
  auto luminaireIndex = [&](const std::string &name) -> uint32_t {
    for (uint32_t i = 0; i < scene.luminaires.size(); ++i)
      if (Scene::luminaireGroupName(i) == name) return i;
    return kInvalidId;
  };
  std::unordered_set<std::string> names;
  for (const LightGroupEntry &entry : lightGroups) {
    LightGroup g;
    g.name = entry.name;
    const uint32_t index = uint32_t(scene.lightGroups.size());
    auto already = [&](const std::string &name, uint32_t other, const FileLoc &loc) {
      if (other != kInvalidId)
        throw Error(loc, "light group " + inQuotes(entry.name) + ": " + inQuotes(name) +
                             " is already in group " + inQuotes(scene.lightGroups[other].name) +
                             " (a light is in one group)");
    };
    for (const auto &[name, loc] : entry.materials) {
      auto it = materialIndex_.find(name);
      if (it == materialIndex_.end()) {
        // A luminaire, the sun or the sky
        const uint32_t l = luminaireIndex(name);
        if (l != kInvalidId) {
          already(name, luminaireGroup[l], loc);
          luminaireGroup[l] = index, g.luminaires.push_back(l);
        } else if (name == Scene::kSunGroup && hasSun) {
          already(name, sunGroup, loc);
          sunGroup = index, g.sun = true;
        } else if (name == Scene::kSkyGroup && hasSky) {
          already(name, skyGroup, loc);
          skyGroup = index, g.sky = true;
        } else {
          throw Error(loc,
                      "light group " + inQuotes(entry.name) + ": no material " + inQuotes(name) +
                          " and no luminaire, sun or sky of that name in the scene "
                          "(materials: " +
                          materialNames() + "; luminaires, sun and sky: " + lightNames() + ")");
        }
        continue;
      }
      const uint32_t m = it->second;
      if (!used[m])
        throw Error(loc,
                    "light group " + inQuotes(entry.name) + ": material " + inQuotes(name) +
                        (scene.materials[m].isEmitter() ? " lights no face" : " does not emit") +
                        " (a group holds emitting materials)");
      already(name, groupOf[m], loc);
      groupOf[m] = index;
      g.materials.push_back(m);
    }
    // A group named after a material must be that material alone: --emission NAME names either
    auto same = materialIndex_.find(g.name);
    if (same != materialIndex_.end() && !(g.singleMaterial() && g.materials[0] == same->second))
      throw Error(entry.loc, "light group " + inQuotes(entry.name) +
                                 " has the name of a material it is not made of alone: give it "
                                 "another name");
    names.insert(g.name);
    scene.lightGroups.push_back(std::move(g));
  }
  // The lights in no group, each a group of its own
  auto own = [&](LightGroup g, const FileLoc &loc, const std::string &what) {
    if (!names.insert(g.name).second)
      throw Error(loc, what + " is in no light group and a group has its name " + inQuotes(g.name) +
                           ": add it to a group or rename the group");
    scene.lightGroups.push_back(std::move(g));
  };
  for (uint32_t m = 0; m < scene.materials.size(); ++m)
    if (used[m] && groupOf[m] == kInvalidId)
      own(LightGroup{scene.materials[m].name, {m}, {}, false, false}, scene.materials[m].loc,
          "emitting material " + inQuotes(scene.materials[m].name));
  for (uint32_t l = 0; l < scene.luminaires.size(); ++l)
    if (luminaireGroup[l] == kInvalidId)
      own(LightGroup{Scene::luminaireGroupName(l), {}, {l}, false, false}, FileLoc{scene.path},
          "luminaire " + std::to_string(l + 1));
  if (hasSun && sunGroup == kInvalidId)
    own(LightGroup{Scene::kSunGroup, {}, {}, true, false}, FileLoc{scene.path}, "the sun");
  if (hasSky && skyGroup == kInvalidId)
    own(LightGroup{Scene::kSkyGroup, {}, {}, false, true}, FileLoc{scene.path}, "the sky");
}

void Loader::applyTransmittance(Material &m, const RGB &t, const FileLoc &loc) {
  const RGB sum = m.reflectance + t;
  if (maxComponent(sum) > 1.0)
    throw Error(loc, "material " + inQuotes(m.name) + ": reflectance + transmittance is (" +
                         fmtNumber(sum.r) + ", " + fmtNumber(sum.g) + ", " + fmtNumber(sum.b) +
                         "), more than 1: the glass would create light");
  m.transmittance = t;
}

void checkReflectance(Loader &loader, RGB &reflectance, const std::string &material,
                      const FileLoc &loc) {
  double lo = std::min({reflectance.r, reflectance.g, reflectance.b});
  double hi = maxComponent(reflectance);
  if (lo >= 0.0 && hi < 1.0) return;
  RGB clamped = glm::clamp(reflectance, RGB(0.0), RGB(0.999));
  loader.diagnose(Severity::Warning, "reflectance-range",
                  "material " + inQuotes(material) + ": reflectance (" + fmtNumber(reflectance.r) +
                      ", " + fmtNumber(reflectance.g) + ", " + fmtNumber(reflectance.b) +
                      ") is outside [0, 1); the solver uses it clamped to [0, 0.999] (" +
                      fmtNumber(clamped.r) + ", " + fmtNumber(clamped.g) + ", " +
                      fmtNumber(clamped.b) + ")",
                  loc, material, -1, hi >= 1.0 ? hi : lo);
  reflectance = clamped;
}

namespace {

std::string lowerExtension(const std::string &path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char &c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

// pi * L * area, summed per material and over all, must be finite: an overflowing emission
// (Ke 1e308) would otherwise turn every radiosity into NaN
void checkEmittedPower(const Loader &loader) {
  const Scene &scene = loader.scene;
  std::vector<RGB> power(scene.materials.size(), RGB(0.0));
  for (const Patch &p : scene.patches)
    power[p.material] += p.area * scene.materialOf(p).emittedRadiosity();
  RGB total(0.0);
  for (size_t m = 0; m < power.size(); ++m) {
    const Material &mat = scene.materials[m];
    // Where the emission was given: the JSON override if there is one, else the MTL
    FileLoc loc = mat.loc;
    for (const MaterialOverride &o : loader.overrides)
      if (o.name == mat.name && o.emission) loc = o.loc;
    const RGB &P = power[m];
    if (!std::isfinite(P.r) || !std::isfinite(P.g) || !std::isfinite(P.b))
      throw Error(loc, "material " + inQuotes(mat.name) + ": emission (" +
                           fmtNumber(mat.emission.r) + ", " + fmtNumber(mat.emission.g) + ", " +
                           fmtNumber(mat.emission.b) +
                           ") over its area emits a power that is not a finite number of watts "
                           "(pi * L * area overflows); scale the emission or the model down");
    total += P;
  }
  if (!std::isfinite(total.r) || !std::isfinite(total.g) || !std::isfinite(total.b))
    throw Error(FileLoc{scene.path},
                "the emitters' total power is not a finite number of watts (pi * L * area "
                "summed overflows); scale the emissions or the model down");
}

void finishScene(Loader &loader) {
  Scene &scene = loader.scene;
  const FileLoc whole{scene.path};
  if (scene.input.faces.empty())
    throw Error(whole,
                "empty scene: no faces (no OBJ 'f' statements or glTF triangles in the geometry)");

  buildPatches(loader);
  splitAtContacts(loader);
  addEmitterBacks(loader);
  if (scene.patches.empty())
    throw Error(whole, "no usable faces: all " + std::to_string(scene.input.faces.size()) +
                           " faces are degenerate (see the degenerate-face warnings)");

  bool emits = std::any_of(scene.patches.begin(), scene.patches.end(),
                           [&](const Patch &p) { return scene.materialOf(p).isEmitter(); });
  if (!emits && scene.nonPolygonLights().empty())
    throw Error(whole,
                "no emitter: no face uses a material with emission (MTL 'Ke' or JSON "
                "\"emission\" > 0), and the scene has no sky, sun or luminaire, so it would be "
                "black");
  checkEmittedPower(loader);
  loader.resolveLightGroups();
  loader.finishDiagnostics();
}

}  // namespace
}  // namespace detail

Scene loadScene(const std::string &path, const LoadOptions &options) {
  try {
    Scene scene;
    scene.path = path;
    scene.inputFiles.push_back(path);
    detail::Loader loader(scene, options);
    std::string ext = detail::lowerExtension(path);
    if (ext == ".json") {
      detail::readJsonScene(loader, path);
    } else if (ext == ".obj") {
      detail::readObj(loader, path, detail::Transform{});
    } else if (ext == ".gltf" || ext == ".glb") {
      detail::readGltf(loader, path, detail::Transform{});
    } else {
      throw Error(FileLoc{path}, "unknown scene file type " + detail::inQuotes(ext) +
                                     " (expected .obj, .gltf, .glb or .json)");
    }
    loader.applyOverrides();
    detail::finishScene(loader);
    return scene;
  } catch (const Error &) {
    throw;
  } catch (const std::bad_alloc &) {
    throw Error(FileLoc{path}, "out of memory while loading the scene");
  } catch (const std::exception &e) {
    throw Error(FileLoc{path}, std::string("cannot load the scene: ") + e.what());
  }
}

bool Scene::hasSkyLight() const {
  // (the ground is lit by the sun and the sky: without either it is black)
  return bool(daylight.sky) ||
         (bool(daylight.sun) && maxComponent(daylight.groundReflectance) > 0.0);
}

std::string Scene::nonPolygonLights() const {
  std::string s;
  if (daylight.sky) s = std::string("sky (") + daylight.sky->name() + ")";
  if (environmentMap) s = "sky (environment map)";
  if (daylight.sun) s += (s.empty() ? "" : ", ") + std::string("sun");
  if (!luminaires.empty())
    s += (s.empty() ? "" : ", ") + std::to_string(luminaires.size()) +
         (luminaires.size() == 1 ? " luminaire" : " luminaires");
  return s;
}

double Scene::totalArea() const {
  double area = 0.0;
  for (const Patch &p : patches) area += p.area;
  return area;
}

RGB Scene::emittedPower() const {
  RGB power(0.0);
  for (const Patch &p : patches) {
    const Material &m = materialOf(p);
    if (m.isEmitter()) power += m.emittedRadiosity() * p.area;
  }
  return power;
}

const Camera *Scene::findCamera(const std::string &name) const {
  if (name.empty()) {
    if (render.camera && !render.camera->empty()) return findCamera(*render.camera);
    return cameras.empty() ? nullptr : &cameras.front();
  }
  for (const Camera &c : cameras)
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace hrad
