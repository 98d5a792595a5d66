// The scene: materials, root patches, cameras and settings, as loaded from OBJ/MTL or a JSON
// scene file.
//
// Units: positions in scene units (any: the solver's knobs are relative to the scene's area and
// emitted power). Material::emission is emitted *radiance* L (W sr^-1 m^-2, MTL Ke); the
// emitted radiosity of a patch is pi * L. Reflectance is the diffuse albedo in [0, 1).
//
// Invariants of a Patch: planar (within 1e-6 of its extent), at least 3 vertices, area > 0, no
// repeated vertices, counter-clockwise seen from the front (the side `normal` points to).
// Its 2D frame maps p = origin + x * tangent + y * bitangent; `polygon` holds the vertices in
// that frame, counter-clockwise.
#pragma once

#include "core/color.h"
#include "core/error.h"
#include "core/math.h"
#include "light/luminaire.h"
#include "light/sky.h"
#include "light/solar.h"

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace hrad {

// An image a material reads, decoded to linear values (8-bit colour from sRGB; alpha and EXR as
// stored). Row 0 is the top of the image, which is v = 1 in texture coordinates.
struct Texture {
  std::string file;  // resolved path, or "model.glb#image3" for an image embedded in a file
  int width = 0;
  int height = 0;
  bool hasAlpha = false;    // the file carried an alpha channel (else alpha is 1)
  std::vector<float> rgba;  // 4 * width * height, linear
  FileLoc loc;              // the statement that first named it
};

// A texture as a material uses it: uv' = uv * scale + offset, wrapped with repeat (MTL -s/-o,
// glTF KHR_texture_transform).
struct TextureMap {
  int32_t texture = -1;  // index into Scene::textures; -1: none
  Vec2 scale{1.0, 1.0};
  Vec2 offset{0.0, 0.0};
  bool present() const { return texture >= 0; }
};

struct Material {
  std::string name;
  RGB reflectance{0.0};   // Kd, diffuse albedo per channel
  RGB emission{0.0};      // Ke, emitted radiance (front side only)
  bool twoSided = false;  // both sides reflect (and emit): the loader adds a reversed patch
  // Made by the loader, not read: the black back of a one-sided emitter whose back faces other
  // geometry (the reversed copies of its patches use it), so that the light reaching that back
  // is carried there by links and reported as absorbed by back faces. Named "<emitter> (back)".
  bool emitterBack = false;
  // Thin glass: the fraction passing straight through, per channel (reflectance + transmittance
  // <= 1). Sun, sky and luminaires pass it per channel; element and cluster links through it
  // carry one number, Visibility::passThrough (docs/lighting.md, thin glass).
  RGB transmittance{0.0};
  // Textured reflectance: the texture's colour times `reflectance` (MTL map_Kd, glTF
  // baseColorTexture with baseColorFactor).
  TextureMap diffuseMap;
  // Cut-outs: where the coverage (alphaMap's texture: its alpha if it has one, else its first
  // channel; else diffuseMap's alpha) is below alphaCutoff, the surface is a hole (MTL map_d, glTF
  // alphaMode MASK with alphaCutoff).
  TextureMap alphaMap;
  bool alphaFromDiffuse = false;  // coverage is diffuseMap's alpha (glTF MASK, PNG with alpha)
  double alphaCutoff = 0.5;
  FileLoc loc;  // where the material was defined (MTL or JSON)

  RGB emittedRadiosity() const { return kPi * emission; }
  bool isEmitter() const { return maxComponent(emission) > 0.0; }
};

struct Patch {
  uint32_t material = 0;
  uint32_t object = 0;    // index into Scene::objects
  uint32_t face = 0;      // index into InputMesh::faces this patch came from
  bool reversed = false;  // the back copy of a two-sided face
  FileLoc loc;            // the face's place in its file

  std::vector<Vec3> vertices;  // 3D, planar, CCW from the front
  // Texture coordinates per vertex (parallel to `vertices`); empty when the face had none.
  std::vector<Vec2> uvs;
  // With uvs: the affine map of the patch frame onto texture coordinates that interpolates them,
  // uv(q) = uvOrigin + q.x * uvDx + q.y * uvDy (a face whose corners do not map affinely is split
  // into triangles while patches are built, so that the map is exact on every patch).
  Vec2 uvOrigin{0.0};
  Vec2 uvDx{0.0};
  Vec2 uvDy{0.0};
  Vec3 normal{0.0, 0.0, 1.0};  // unit, front side
  Vec3 origin{0.0};            // 2D frame
  Vec3 tangent{1.0, 0.0, 0.0};
  Vec3 bitangent{0.0, 1.0, 0.0};
  std::vector<Vec2> polygon;  // vertices in the frame, CCW
  Bounds2 bounds2;            // of polygon
  double area = 0.0;

  Vec3 to3D(const Vec2 &p) const { return origin + p.x * tangent + p.y * bitangent; }
  Vec2 to2D(const Vec3 &p) const {
    Vec3 d = p - origin;
    return {glm::dot(d, tangent), glm::dot(d, bitangent)};
  }
  bool hasUvs() const { return !uvs.empty(); }
  Vec2 uvAt(const Vec2 &q) const { return uvOrigin + q.x * uvDx + q.y * uvDy; }
  Vec2 uvAt(const Vec3 &p) const { return uvAt(to2D(p)); }
};

struct Camera {
  std::string name;
  Vec3 eye{0.0};
  Vec3 target{0.0, 0.0, -1.0};
  Vec3 up{0.0, 1.0, 0.0};
  double vfovDeg = 40.0;  // vertical field of view, degrees
  int width = 0;          // 0: not given
  int height = 0;
  FileLoc loc;
};

// A finding about the input model (hrad check, and warnings while loading).
enum class Severity { Info, Warning, Error };

struct Diagnostic {
  Severity severity = Severity::Warning;
  std::string code;     // stable identifier, e.g. "non-planar", "duplicate-face"
  std::string message;  // human-readable, self-contained
  FileLoc loc;          // file and line of the offending statement
  std::string object;   // o/g name, or material name for material findings
  int64_t face = -1;    // input face index, -1 if not about one face
  double value = 0.0;   // the measured quantity (deviation, area, gap...), 0 if none
};

// The polygons as read, before planarity splits and degeneracy removal (what `check` inspects).
struct InputFace {
  std::vector<uint32_t> vertices;  // indices into InputMesh::positions
  std::vector<uint32_t> uvs;       // indices into InputMesh::uvs, parallel to vertices, or empty
  uint32_t material = 0;
  uint32_t object = 0;
  FileLoc loc;
};

struct InputMesh {
  std::vector<Vec3> positions;
  std::vector<Vec2> uvs;  // texture coordinates (OBJ vt, glTF TEXCOORD_0)
  std::vector<InputFace> faces;
};

// Settings a scene file may carry; unset fields fall back to the CLI's defaults.
struct SolverSettings {
  std::optional<double> eps;
  std::optional<double> minArea;
  std::optional<std::string> oracle;
  std::optional<std::string> quality;
  std::optional<int> visibilitySamples;
  std::optional<double> tolerance;
};

struct RenderSettings {
  std::optional<std::string> camera;
  std::optional<int> width, height, spp;
  std::optional<std::string> mode;
  std::optional<double> exposure;
};

// The sky of type "environment": a latitude-longitude EXR that the scene layer does not read
// (OpenEXR lives in src/image). The caller reads `file` (image/exr.h), builds a
// light::EnvironmentSky with `rotationDeg`, scales it by the given luminance or illuminance if
// any, and stores it in Scene::daylight.sky.
struct EnvironmentMapSettings {
  std::string file;  // resolved against the scene file's directory
  double rotationDeg = 0.0;
  std::optional<double> zenithLuminance, horizontalIlluminance;  // cd/m^2, lux
  FileLoc loc;
};

// A named set of lights whose light a saved solution keeps apart from the others
// (radiosity/light_groups.h), so that `hrad relight` can dim, colour or switch it off by a weight
// without iterating: emitting materials, luminaires, the sun, the sky (with the ground below the
// horizon). JSON "light_groups" names some; every emitting material in none of them is a group of
// its own, named after it, then every luminaire ("luminaire N", N counted from 1 in the JSON
// order), the sun ("sun") and the sky with its ground ("sky").
struct LightGroup {
  std::string name;
  std::vector<uint32_t> materials;   // indices into Scene::materials, all emitting
  std::vector<uint32_t> luminaires;  // indices into Scene::luminaires
  bool sun = false, sky = false;
  bool singleMaterial() const {
    return materials.size() == 1 && luminaires.empty() && !sun && !sky;
  }
};

struct Scene {
  std::string path;  // the file it was loaded from
  // Every file the loader read: path, then the OBJ files a JSON scene names and the MTL files
  // (outputs must not overwrite them, core/atomic_file.h)
  std::vector<std::string> inputFiles;
  std::vector<Material> materials;
  std::vector<Texture> textures;  // the images materials name (Material::diffuseMap, ::alphaMap)
  std::vector<std::string> objects;
  std::vector<Patch> patches;
  std::vector<Camera> cameras;
  SolverSettings solver;
  RenderSettings render;
  InputMesh input;
  std::vector<Diagnostic> diagnostics;  // found while loading (dropped faces, splits, ignored keys)
  Bounds3 bounds;
  // The length of one scene unit in metres (JSON "unit"; default 1). Only point sources need it:
  // their irradiance I cos / d^2 takes d in metres.
  double metresPerUnit = 1.0;
  // Light sources other than emitting polygons (docs/lighting.md), solved beside them (the
  // radiosity layer's DirectLight). daylight.frame is the site's (JSON "site"; default y up,
  // north -z).
  light::Daylight daylight;
  std::optional<EnvironmentMapSettings> environmentMap;
  std::vector<light::Luminaire> luminaires;
  // The light groups (LightGroup): those of JSON "light_groups" in file order, then one per
  // emitting material left out of them, in material order, then one per luminaire, the sun and
  // the sky left out of them. Every emitting material, luminaire, sun and sky is in exactly one.
  std::vector<LightGroup> lightGroups;
  // The light group names of luminaire i, the sun and the sky
  static std::string luminaireGroupName(size_t i) { return "luminaire " + std::to_string(i + 1); }
  static constexpr const char *kSunGroup = "sun", *kSkyGroup = "sky";
  // Whether the scene has a sky group's light: a sky, or a lit ground below the horizon
  bool hasSkyLight() const;

  double totalArea() const;  // of all patches, a two-sided face's back copy included
  RGB emittedPower() const;  // sum over patches of pi * L * area, W
  const Material &materialOf(const Patch &p) const { return materials[p.material]; }
  // "sky (overcast), sun, 2 luminaires": the light sources other than emitting polygons, or ""
  std::string nonPolygonLights() const;
  // The camera of that name, or nullptr. An empty name means the default camera: render.camera
  // if set, else the first one listed.
  const Camera *findCamera(const std::string &name) const;
};

struct LoadOptions {
  // Polled while loading, at least every second: once it is set (a Ctrl-C handler, like
  // SolverOptions::cancel), loadScene throws LoadInterrupted. Null: never interrupted.
  std::atomic<bool> *cancel = nullptr;
};

// Thrown by loadScene when LoadOptions::cancel was set.
class LoadInterrupted : public Error {
 public:
  using Error::Error;
};

// Loads a .obj (with its MTL) or a .json scene file, with a progress display on stderr (see
// core/log.h) for loads longer than a second. Throws hrad::Error with file and line for
// malformed input, a missing file, an empty scene, a scene without an emitter, or a material whose
// emitted power (pi * L * area summed over its patches) is not a finite number of watts.
Scene loadScene(const std::string &path, const LoadOptions &options = {});

}  // namespace hrad
