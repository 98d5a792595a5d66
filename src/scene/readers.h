// Private to the scene module: the state shared by the OBJ/MTL reader, the JSON scene reader and
// the patch builder while one scene loads.
//
// Every reader throws hrad::Error with the file and line of the first hard problem and records
// softer findings as Diagnostics through Loader::diagnose (capped per code so that a huge messy
// model keeps memory bounded; the overflow is summarised as one "diagnostics-truncated" entry).
#pragma once

#include "scene/scene.h"

#include <cstddef>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace hrad::detail {

// Input limits (see docs/scene-format.md).
inline constexpr size_t kMaxLineBytes = size_t(1) << 20;   // one OBJ/MTL statement
inline constexpr size_t kMaxJsonBytes = size_t(16) << 20;  // one JSON scene file
inline constexpr int kMaxJsonDepth = 64;                   // JSON nesting
inline constexpr size_t kMaxUnknownKeywords = 64;          // distinct unknown OBJ statements
inline constexpr size_t kMaxDiagnosticsPerCode = 200;      // the rest is counted, not kept

// Patch building thresholds, relative to a face's extent (its bounding-box diagonal).
inline constexpr double kRepeatedVertexRel = 1e-9;   // |p_i - p_i+1| at or below: one vertex
inline constexpr double kDegenerateAreaRel = 1e-12;  // area at or below (x extent^2): dropped
inline constexpr double kNonPlanarRel = 1e-6;        // distance to the Newell plane above: split
inline constexpr size_t kMaxEarClipVertices = 256;   // larger non-planar faces: CDT
// Texture coordinates of a face's corners are an affine image of its plane when the fitted map
// reproduces each within this (plus this relative to the face's extent in texture space).
inline constexpr double kUvAffineAbs = 1e-5;
inline constexpr double kUvAffineRel = 1e-4;

// Maps positions of one OBJ file into the scene: p' = scale * p + translate.
struct Transform {
  Vec3 scale{1.0};
  Vec3 translate{0.0};

  Vec3 apply(const Vec3 &p) const { return scale * p + translate; }
  bool mirrors() const { return scale.x * scale.y * scale.z < 0.0; }
};

// A material entry of a JSON scene file: overrides the MTL material of that name, or defines a
// new one that `usemtl` may name.
struct MaterialOverride {
  std::string name;
  std::optional<RGB> reflectance;
  std::optional<RGB> emission;
  std::optional<bool> twoSided;
  std::optional<RGB> transmittance;
  FileLoc loc;
};

// A group of JSON "light_groups": its name and its materials' names, resolved once every
// material is known (Loader::resolveLightGroups).
struct LightGroupEntry {
  std::string name;
  std::vector<std::pair<std::string, FileLoc>> materials;
  FileLoc loc;
};

class Loader {
 public:
  explicit Loader(Scene &scene, const LoadOptions &options = {}) : scene(scene), options(options) {}

  Scene &scene;
  const LoadOptions options;

  // Throws LoadInterrupted once options.cancel is set. Cheap: call it every few thousand items.
  void poll() const {
    if (options.cancel && options.cancel->load(std::memory_order_relaxed))
      throw LoadInterrupted(FileLoc{scene.path}, "interrupted while loading the scene");
  }
  std::vector<MaterialOverride> overrides;   // from the JSON scene file, in file order
  std::vector<LightGroupEntry> lightGroups;  // JSON "light_groups", in file order
  // Texture statement options already reported as ignored (each is reported once per scene)
  std::unordered_set<std::string> ignoredTextureOptions;

  void diagnose(Severity severity, const std::string &code, const std::string &message,
                const FileLoc &loc, const std::string &object = {}, int64_t face = -1,
                double value = 0.0);
  void warn(const std::string &code, const std::string &message, const FileLoc &loc) {
    diagnose(Severity::Warning, code, message, loc);
  }

  uint32_t objectId(const std::string &name);

  // Adds a material defined in an MTL file; a second definition of a name keeps the first one
  // (with a "duplicate-material" warning). Returns the material's index.
  uint32_t addMaterial(Material material);
  // The material `usemtl name` refers to: one from an MTL file, or a new one from the JSON scene
  // file's "materials" (created on first use).
  std::optional<uint32_t> findMaterial(const std::string &name);
  // True if a material of that name exists (defined by a file or created by findMaterial).
  bool hasMaterial(const std::string &name) const { return materialIndex_.count(name) > 0; }
  uint32_t defaultMaterial();  // white Kd 0.5, for faces without usemtl

  // Texture loading, shared by the MTL and glTF readers: decodes an image file once per
  // canonical path (or an embedded image once per name) into Scene::textures and returns its
  // index. A missing or undecodable image is a "missing-texture" warning at `loc` naming the file
  // and the reason, and returns -1 (the material keeps its flat reflectance).
  int32_t textureFromFile(const std::string &path, const FileLoc &loc);
  int32_t textureFromMemory(const std::string &name, const unsigned char *data, size_t size,
                            const FileLoc &loc);
  std::string materialNames(size_t max = 12) const;

  // True the first time a (canonical) MTL path is seen; records it in Scene::inputFiles.
  bool firstLoad(const std::string &canonicalPath) {
    if (!loadedMtl_.insert(canonicalPath).second) return false;
    scene.inputFiles.push_back(canonicalPath);
    return true;
  }

  // Applies the JSON material overrides once all geometry is read.
  void applyOverrides();
  // Fills Scene::lightGroups from `lightGroups` and the emitting materials the patches use
  // (after applyOverrides and the patches).
  void resolveLightGroups();
  // Sets a material's transmittance: an error if reflectance + transmittance exceeds 1 in a
  // channel.
  void applyTransmittance(Material &m, const RGB &transmittance, const FileLoc &loc);
  // Adds the summary of capped diagnostics.
  void finishDiagnostics();

 private:
  std::unordered_map<std::string, uint32_t> materialIndex_;
  std::unordered_map<std::string, uint32_t> objectIndex_;
  std::unordered_set<std::string> loadedMtl_;
  // Textures by canonical path (or embedded name): their index, or -1 with the reason they
  // could not be decoded (each later reference warns again at its own line, without decoding).
  std::unordered_map<std::string, int32_t> textureIndex_;
  std::unordered_map<std::string, std::string> textureFailure_;
  int32_t addTexture(const std::string &key, bool isFile, const FileLoc &loc,
                     const unsigned char *data, size_t size);
  std::map<std::string, size_t> codeCount_;
  uint32_t defaultMaterial_ = kInvalidId;
};

// Clamps a reflectance to [0, 0.999] with a "reflectance-range" warning if it was outside [0, 1).
void checkReflectance(Loader &loader, RGB &reflectance, const std::string &material,
                      const FileLoc &loc);

// One OBJ file as read: positions untransformed, face vertices indexing them, materials and
// objects resolved to the loader's ids. Read once, it can be placed several times.
struct ObjModel {
  std::vector<Vec3> positions;
  std::vector<Vec2> uvs;  // vt
  std::vector<InputFace> faces;
};

// Reads one OBJ file (and the MTL files it names, into loader.scene.materials); its findings go
// to the loader's diagnostics.
ObjModel parseObj(Loader &loader, const std::string &path);

// Appends faces indexing `positions` and `uvs` to loader.scene.input, each position mapped by
// `place`, each face reversed if `mirrors`; an error naming `path` if the scene's indices would
// overflow. Shared by the OBJ and glTF instances.
void appendInputFaces(Loader &loader, const std::string &path, const std::vector<Vec3> &positions,
                      const std::vector<Vec2> &uvs, const std::vector<InputFace> &faces,
                      const std::function<Vec3(const Vec3 &)> &place, bool mirrors);
// The same, taking the faces over.
void appendInputFaces(Loader &loader, const std::string &path, const std::vector<Vec3> &positions,
                      const std::vector<Vec2> &uvs, std::vector<InputFace> &&faces,
                      const std::function<Vec3(const Vec3 &)> &place, bool mirrors);

// Appends a placed copy of a model to loader.scene.input (faces reversed if the transform
// mirrors); the second form takes the model's faces over (its last copy).
void addObjInstance(Loader &loader, const ObjModel &model, const std::string &path,
                    const Transform &transform);
void addObjInstance(Loader &loader, ObjModel &&model, const std::string &path,
                    const Transform &transform);

// parseObj, then addObjInstance.
void readObj(Loader &loader, const std::string &path, const Transform &transform);

// One glTF 2.0 file as read (docs/scene-format.md#gltf): the triangles of its scene with the
// node transforms applied (metres, glTF's frame), materials and objects resolved to the loader's
// ids, texture coordinates in hrad's convention (v up), and its perspective cameras and lights in
// the same frame. Read once, it can be placed several times.
struct GltfModel {
  std::vector<Vec3> positions;
  std::vector<Vec2> uvs;
  std::vector<InputFace> faces;
  std::vector<Camera> cameras;
  std::vector<light::Luminaire> luminaires;  // KHR_lights_punctual point and spot lights
  struct Sun {                               // the first directional light
    Vec3 toward;                             // unit, toward the light
    double illuminance = 0.0;                // lux
    RGB color{1.0};
    std::string what;  // how messages name the light
  };
  std::optional<Sun> sun;
};

// Reads a .gltf (with its buffers) or .glb file; materials go to loader.scene.materials.
GltfModel parseGltf(Loader &loader, const std::string &path);

// Appends a placed copy of a model: its positions converted from metres to scene units
// (Scene::metresPerUnit), then transformed (faces reversed if the transform mirrors); its lights
// to Scene::luminaires and Scene::daylight.sun, and, if withCameras, its cameras (names made
// unique).
void addGltfInstance(Loader &loader, const GltfModel &model, const std::string &path,
                     const Transform &transform, bool withCameras);

// parseGltf, then addGltfInstance with the cameras.
void readGltf(Loader &loader, const std::string &path, const Transform &transform);

// Reads a JSON scene file: settings, cameras, material overrides, then its geometry.
void readJsonScene(Loader &loader, const std::string &path);

// Turns loader.scene.input into root patches (Scene::patches, ::bounds), with diagnostics.
void buildPatches(Loader &loader);

// Fills `patch` (plane, frame, 2D polygon, area) from planar CCW vertices. False if its area is
// at most minArea or its frame is degenerate.
bool makePatch(const std::vector<Vec3> &vertices, double minArea, Patch &patch);

// Sets patch's affine texture map (Patch::uvOrigin, uvDx, uvDy) from its vertices' uvs. False
// if the corners' coordinates are not an affine image of the plane (then the map is the least-
// squares fit); true for a patch without uvs.
bool fitUvMap(Patch &patch);
// A piece of `parent` (a split of it, or its reversed copy) takes its texture coordinates from
// the parent's map.
void inheritUvs(const Patch &parent, Patch &piece);

// Splits patches along the lines where another surface stands on them (an edge of a
// non-parallel patch lying inside the patch), so that no element straddles a wall's foot.
void splitAtContacts(Loader &loader);

// Gives each patch of a one-sided emitter that has geometry behind its plane a reversed copy of
// a black material (Material::emitterBack), appended to Scene::patches.
void addEmitterBacks(Loader &loader);

// Small text helpers shared by the readers.
std::string inQuotes(std::string_view text, size_t max = 60);
std::string fmtNumber(double value);
std::string systemError(int err);

}  // namespace hrad::detail
