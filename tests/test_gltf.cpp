// glTF 2.0 input: the node hierarchy, primitives, materials, cameras and lights of small files
// built here, the same scene as .gltf and .glb, glTF in a JSON scene, one regression test per
// kind of malformed input (each an hrad::Error naming the file and the object), and a round trip:
// the Cornell box exported as glTF solves to the same radiosity as the OBJ.
#include <doctest/doctest.h>

#include "gltf_builder.h"
#include "test_util.h"

#include "gltf/gltf.h"
#include "radiosity/solver.h"
#include "scene/scene.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

using namespace hrad;
using hrad::test::GltfBuilder;
using json = nlohmann::json;

namespace {

struct TempDir : test::TempDir {
  TempDir() : test::TempDir("hrad-test-gltf") {}
};

// Loading must fail with an hrad::Error at `path` whose message contains every one of `what`.
void expectError(const std::string &path, std::initializer_list<std::string> what) {
  try {
    loadScene(path);
    FAIL("loaded without an error");
  } catch (const Error &e) {
    const std::string msg = e.what();
    INFO("message: " << msg);
    CHECK(e.loc().file == path);
    CHECK(msg.rfind(path, 0) == 0);
    for (const std::string &w : what) CHECK(msg.find(w) != std::string::npos);
  }
}

size_t countCode(const Scene &s, const std::string &code) {
  size_t n = 0;
  for (const Diagnostic &d : s.diagnostics) n += d.code == code;
  return n;
}

const Material &materialNamed(const Scene &s, const std::string &name) {
  for (const Material &m : s.materials)
    if (m.name == name) return m;
  FAIL("no material " << name);
  return s.materials.front();
}

Vec3 faceNormal(const Scene &s, const InputFace &f) {
  const Vec3 &a = s.input.positions[f.vertices[0]], &b = s.input.positions[f.vertices[1]],
             &c = s.input.positions[f.vertices[2]];
  return glm::normalize(glm::cross(b - a, c - a));
}

}  // namespace

TEST_CASE("gltf: nodes, transforms, instancing, mirroring and texture coordinates") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  // a unit triangle in z = 0 facing +z, with texture coordinates, placed three times
  size_t red = g.material({{"name", "red"},
                           {"pbrMetallicRoughness", {{"baseColorFactor", {0.6, 0.1, 0.1, 1}}}},
                           {"doubleSided", true}});
  size_t tri = g.mesh("tri", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {}, int(red),
                      {{0.0, 0.0}, {1.0, 0.0}, {0.0, 0.25}});
  // a parent moved by +5 in x with a child turned 90 degrees about y (TRS) and scaled by 2
  size_t child = g.node({{"name", "turned"},
                         {"mesh", tri},
                         {"rotation", {0, std::sin(kPi / 4), 0, std::cos(kPi / 4)}},
                         {"scale", {2, 2, 2}}},
                        false);
  g.node({{"name", "parent"}, {"translation", {5, 0, 0}}, {"children", {child}}});
  // the same mesh under a mirroring matrix (x -> -x), column-major
  g.node({{"name", "mirrored"},
          {"mesh", tri},
          {"matrix", {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 3, 1}}});
  const std::string path = dir.write("scene.gltf", g.gltfText());
  const Scene s = loadScene(path);

  REQUIRE(s.input.faces.size() == 6);  // 2 floor, 2 light, 2 x 1 triangle
  const InputFace &turned = s.input.faces[4], &mirrored = s.input.faces[5];
  // turned: (x, y, z) -> R_y(90) * 2 (x, y, z) + (5, 0, 0); R_y(90) maps +x to -z
  CHECK(glm::length(s.input.positions[turned.vertices[1]] - Vec3(5, 0, -2)) < 1e-12);
  CHECK(glm::length(s.input.positions[turned.vertices[2]] - Vec3(5, 2, 0)) < 1e-12);
  CHECK(glm::length(faceNormal(s, turned) - Vec3(1, 0, 0)) < 1e-12);  // +z turned to +x
  // mirrored: x negated and moved to z = 3; the winding is reversed so it still faces +z
  CHECK(glm::length(faceNormal(s, mirrored) - Vec3(0, 0, 1)) < 1e-12);
  CHECK(s.objects[mirrored.object] == "mirrored");
  CHECK(s.objects[turned.object] == "turned");
  // texture coordinates per corner, v flipped to hrad's convention (v up the image)
  REQUIRE(turned.uvs.size() == 3);
  CHECK(s.input.uvs[turned.uvs[2]] == Vec2(0.0, 0.75));
  CHECK(s.input.uvs[turned.uvs[1]] == Vec2(1.0, 1.0));
  REQUIRE(mirrored.uvs.size() == 3);
  // reversed with the vertices: each corner keeps its own coordinates
  for (size_t k = 0; k < 3; ++k) {
    const Vec3 p = s.input.positions[mirrored.vertices[k]];
    const Vec2 t = s.input.uvs[mirrored.uvs[k]];
    if (p.x == 0.0 && p.y == 0.0) CHECK(t == Vec2(0.0, 1.0));
    if (p.x == -1.0) CHECK(t == Vec2(1.0, 1.0));
    if (p.y == 1.0) CHECK(t == Vec2(0.0, 0.75));
  }
  CHECK(s.input.faces[0].uvs.empty());  // the floor has none
  // materials: base colour as reflectance, doubleSided as two-sided, emission
  CHECK(materialNamed(s, "red").twoSided);
  CHECK(materialNamed(s, "red").reflectance == RGB(0.6, 0.1, 0.1));
  CHECK(materialNamed(s, "lamp").emission == RGB(1.0));
  CHECK_FALSE(materialNamed(s, "white").twoSided);
  // a two-sided material's faces get back copies
  size_t reversed = 0;
  for (const Patch &p : s.patches) reversed += p.reversed;
  CHECK(reversed == 2);
}

TEST_CASE("gltf: the same scene as .gltf with a .bin, as .glb, and listed in a JSON scene") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  g.doc["cameras"] = {{{"name", "view"},
                       {"type", "perspective"},
                       {"perspective", {{"yfov", 0.7}, {"znear", 0.01}}}}};
  g.node({{"camera", 0}, {"translation", {0, 1, 3}}});
  const std::string a = dir.write("embedded.gltf", g.gltfText());
  dir.write("data.bin", g.bin);
  const std::string b = dir.write("external.gltf", g.gltfTextWithBin("data.bin"));
  const std::string c = dir.write("binary.glb", g.glb());
  const Scene sa = loadScene(a), sb = loadScene(b), sc = loadScene(c);
  REQUIRE(sa.patches.size() == 4);
  for (const Scene *s : {&sb, &sc}) {
    REQUIRE(s->patches.size() == sa.patches.size());
    for (size_t i = 0; i < sa.patches.size(); ++i)
      CHECK(s->patches[i].vertices == sa.patches[i].vertices);
  }
  CHECK(std::find(sb.inputFiles.begin(), sb.inputFiles.end(), dir.path("data.bin")) !=
        sb.inputFiles.end());

  // In a JSON scene: metres to the scene's unit (mm here), then the listing's transform; the
  // same file twice is two copies
  const std::string scene = dir.write("scene.json", R"({"hrad_scene": 1, "unit": "mm",
    "geometry": [{"file": "binary.glb"},
                 {"file": "binary.glb", "transform": {"translate": [5000, 0, 0]}},
                 {"file": "box.obj"}],
    "materials": {"white": {"reflectance": 0.25}},
    "cameras": {"view": {"eye": [0, 1, 5], "target": [0, 0, 0]}}})");
  dir.write("box.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n");
  const Scene sj = loadScene(scene);
  REQUIRE(sj.input.faces.size() == 9);
  CHECK(glm::length(sj.input.positions[sj.input.faces[0].vertices[0]] - Vec3(-1000, 0, -1000)) <
        1e-9);
  CHECK(glm::length(sj.input.positions[sj.input.faces[4].vertices[0]] - Vec3(4000, 0, -1000)) <
        1e-9);
  CHECK(materialNamed(sj, "white").reflectance == RGB(0.25));  // the JSON override applies
  // the glTF camera (once, with the first listing) is renamed: the JSON scene has a "view"
  REQUIRE(sj.cameras.size() == 2);
  CHECK(sj.cameras[1].name == "view#2");
  CHECK(glm::length(sj.cameras[1].eye - Vec3(0, 1000, 3000)) < 1e-9);
}

TEST_CASE("gltf: KHR_texture_transform and texCoord select and transform the coordinates") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  g.doc["textures"] = {json::object()};
  size_t m = g.material({{"name", "atlas"},
                         {"pbrMetallicRoughness",
                          {{"baseColorTexture",
                            {{"index", 0},
                             {"extensions",
                              {{"KHR_texture_transform",
                                {{"offset", {0.5, 0.0}},
                                 {"scale", {2.0, 2.0}},
                                 {"rotation", kPi / 2},
                                 {"texCoord", 1}}}}}}}}}});
  size_t tri = g.mesh("tri", {{0, 1, 0}, {1, 1, 0}, {0, 1, 1}}, {}, int(m));
  // TEXCOORD_0 is ignored: the transform names set 1
  g.doc["meshes"][tri]["primitives"][0]["attributes"]["TEXCOORD_0"] =
      g.uvs({{9, 9}, {9, 9}, {9, 9}});
  g.doc["meshes"][tri]["primitives"][0]["attributes"]["TEXCOORD_1"] =
      g.uvs({{0, 0}, {1, 0}, {0, 1}});
  g.node({{"mesh", tri}});
  const Scene s = loadScene(dir.write("transform.gltf", g.gltfText()));
  const InputFace &f = s.input.faces.back();
  REQUIRE(f.uvs.size() == 3);
  // (u, v) scaled by 2, turned by 90 degrees ((u, v) -> (v, -u)), moved by (0.5, 0), then
  // v' = 1 - v: (0, 0) -> (0.5, 1); (1, 0) -> (0.5, 3); (0, 1) -> (2.5, 1)
  const Vec2 expected[3] = {{0.5, 1.0}, {0.5, 3.0}, {2.5, 1.0}};
  for (int k = 0; k < 3; ++k) {
    INFO(k);
    CHECK(glm::length(s.input.uvs[f.uvs[size_t(k)]] - expected[k]) < 1e-12);
  }
}

TEST_CASE("gltf: strips and fans become triangles of the right winding") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  // a strip of 4 vertices (2 triangles) and a fan of 5 (3 triangles), all in y = 1 facing +y
  size_t strip = g.mesh("strip", {{0, 1, 0}, {0, 1, 1}, {1, 1, 0}, {1, 1, 1}}, {}, 0);
  size_t fan = g.mesh("fan", {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}, {0.5, 1, -1}}, {}, 0);
  g.doc["meshes"][strip]["primitives"][0]["mode"] = 5;
  g.doc["meshes"][fan]["primitives"][0]["mode"] = 6;
  g.node({{"mesh", strip}});
  g.node({{"mesh", fan}});
  const Scene s = loadScene(dir.write("strips.gltf", g.gltfText()));
  REQUIRE(s.input.faces.size() == 4 + 2 + 3);
  for (size_t f = 4; f < s.input.faces.size(); ++f)
    CHECK(glm::length(faceNormal(s, s.input.faces[f]) - Vec3(0, 1, 0)) < 1e-12);
}

TEST_CASE("gltf: KHR_materials_transmission is thin glass, its factor checked") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  // A pane of base colour (0.8, 0.9, 0.6) passing 0.75: transmittance 0.75 x base colour,
  // reflectance 0.25 x base colour (the MTL rule with d = 0.25)
  size_t pane =
      g.material({{"name", "pane"},
                  {"pbrMetallicRoughness", {{"baseColorFactor", {0.8, 0.9, 0.6, 1}}}},
                  {"extensions",
                   {{"KHR_materials_transmission",
                     {{"transmissionFactor", 0.75}, {"transmissionTexture", {{"index", 0}}}}}}}});
  size_t m = g.mesh("pane", {{-1, 1, -1}, {-1, 1, 1}, {1, 1, 1}}, {}, int(pane));
  g.node({{"mesh", m}});
  g.doc["extensionsUsed"] = {"KHR_materials_transmission"};
  const Scene s = loadScene(dir.write("pane.gltf", g.gltfText()));
  const Material &p = materialNamed(s, "pane");
  CHECK(glm::length(p.transmittance - RGB(0.6, 0.675, 0.45)) < 1e-12);
  CHECK(glm::length(p.reflectance - RGB(0.2, 0.225, 0.15)) < 1e-12);
  CHECK(glm::length(materialNamed(s, "white").transmittance) == 0.0);
  bool info = false, texture = false;
  for (const Diagnostic &d : s.diagnostics) {
    info = info || (d.code == "gltf-transmission" && d.value == 0.75);
    texture = texture || (d.code == "ignored-texture" &&
                          d.message.find("transmissionTexture") != std::string::npos);
  }
  CHECK(info);
  CHECK(texture);
  // A factor outside [0, 1] is an error naming the material
  g.doc["materials"][pane]["extensions"]["KHR_materials_transmission"]["transmissionFactor"] = 1.5;
  try {
    loadScene(dir.write("bad_pane.gltf", g.gltfText()));
    FAIL("no error");
  } catch (const Error &e) {
    CHECK(std::string(e.what()).find("transmissionFactor must be a number in [0, 1]") !=
          std::string::npos);
    CHECK(std::string(e.what()).find("pane") != std::string::npos);
  }
}

TEST_CASE("gltf: emission strength, alpha modes, cameras and punctual lights") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  g.doc["materials"][1]["emissiveFactor"] = {1.0, 0.5, 0.25};
  g.doc["materials"][1]["extensions"] = {
      {"KHR_materials_emissive_strength", {{"emissiveStrength", 8}}}};
  size_t leaf = g.material({{"name", "leaf"},
                            {"alphaMode", "MASK"},
                            {"pbrMetallicRoughness", {{"baseColorFactor", {0.2, 0.6, 0.2, 0.3}}}}});
  size_t blend = g.material({{"name", "glass"}, {"alphaMode", "BLEND"}});
  size_t m1 = g.mesh("leaf", {{0, 1, 0}, {1, 1, 0}, {0, 1, 1}}, {}, int(leaf));
  size_t m2 = g.mesh("glass", {{0, 1, 0}, {1, 1, 0}, {0, 1, 1}}, {}, int(blend));
  g.node({{"mesh", m1}});
  g.node({{"mesh", m2}});
  g.doc["cameras"] = {{{"name", "view"},
                       {"type", "perspective"},
                       {"perspective", {{"yfov", kPi / 4}, {"znear", 0.1}}}},
                      {{"type", "orthographic"},
                       {"orthographic", {{"xmag", 1}, {"ymag", 1}, {"znear", 0.1}, {"zfar", 10}}}}};
  // the camera at (0, 1, 5) looking down -z: turned 90 degrees about y it looks down -x
  g.node({{"name", "cam"},
          {"camera", 0},
          {"translation", {0, 1, 5}},
          {"rotation", {0, std::sin(kPi / 4), 0, std::cos(kPi / 4)}}});
  g.node({{"camera", 1}});
  g.doc["extensionsUsed"] = {"KHR_lights_punctual", "KHR_materials_emissive_strength"};
  g.doc["extensions"] = {{"KHR_lights_punctual",
                          {{"lights",
                            {{{"type", "point"}, {"intensity", 100}, {"color", {1, 0.5, 0.5}}},
                             {{"type", "spot"},
                              {"intensity", 50},
                              {"spot", {{"innerConeAngle", 0.2}, {"outerConeAngle", 0.5}}}},
                             {{"type", "directional"}, {"intensity", 80000}}}}}}};
  auto light = [](int i) { return json{{"KHR_lights_punctual", {{"light", i}}}}; };
  g.node({{"name", "bulb"}, {"translation", {1, 1.5, 0}}, {"extensions", light(0)}});
  // a spot at (0, 3, 0) pointing down: -z turned to -y by -90 degrees about x
  g.node({{"translation", {0, 3, 0}},
          {"rotation", {-std::sin(kPi / 4), 0, 0, std::cos(kPi / 4)}},
          {"extensions", light(1)}});
  // the sun shining down -z turned toward -y and tilted: from above, toward the sun +y+z
  g.node({{"rotation", {-std::sin(kPi / 8), 0, 0, std::cos(kPi / 8)}}, {"extensions", light(2)}});
  const Scene s = loadScene(dir.write("lights.gltf", g.gltfText()));

  CHECK(test::relDiff(materialNamed(s, "lamp").emission.g, 4.0) < 1e-15);
  // MASK with alpha 0.3 below the cutoff 0.5 and no texture: nothing of it is left
  CHECK(countCode(s, "cut-out-material") == 2);  // the material, and the count of primitives
  for (const InputFace &f : s.input.faces) CHECK(s.materials[f.material].name != "leaf");
  CHECK(countCode(s, "alpha-blend") == 1);
  // cameras: the perspective one, the orthographic one skipped
  REQUIRE(s.cameras.size() == 1);
  const Camera &cam = s.cameras[0];
  CHECK(cam.name == "view");
  CHECK(test::relDiff(cam.vfovDeg, 45.0) < 1e-12);
  CHECK(glm::length(cam.eye - Vec3(0, 1, 5)) < 1e-12);
  CHECK(glm::length(cam.target - cam.eye - Vec3(-1, 0, 0)) < 1e-12);
  CHECK(glm::length(cam.up - Vec3(0, 1, 0)) < 1e-12);
  CHECK(countCode(s, "camera-skipped") == 1);
  // lights: a point of 100 cd, a spot of 50 cd on its axis with its cone, and the sun
  REQUIRE(s.luminaires.size() == 2);
  const light::Luminaire &bulb = s.luminaires[0], &spot = s.luminaires[1];
  CHECK(bulb.name == "point");
  CHECK(glm::length(bulb.position - Vec3(1, 1.5, 0)) < 1e-12);
  CHECK(test::relDiff(bulb.intensityToward(Vec3(0, 1, 0)), 100.0) < 1e-12);
  CHECK(bulb.color == RGB(1, 0.5, 0.5));
  CHECK(glm::length(spot.frame.aim() - Vec3(0, -1, 0)) < 1e-12);
  CHECK(test::relDiff(spot.intensityToward(Vec3(0, -1, 0)), 50.0) < 1e-12);
  const double outer = 0.5, inner = 0.2;
  CHECK(spot.intensityToward(Vec3(std::sin(outer + 0.01), -std::cos(outer + 0.01), 0)) == 0.0);
  CHECK(test::relDiff(
            spot.intensityToward(Vec3(std::sin(inner - 0.01), -std::cos(inner - 0.01), 0)), 50.0) <
        1e-12);
  REQUIRE(s.daylight.sun);
  CHECK(s.daylight.sun->normalIlluminance == 80000.0);
  // toward the sun: +z turned by -45 degrees about x is (0, sin 45, cos 45); local z is up
  const Vec3 toward = s.daylight.frame.toScene(s.daylight.sun->direction);
  CHECK(glm::length(toward - Vec3(0, std::sqrt(0.5), std::sqrt(0.5))) < 1e-12);
}

// ---- malformed input: each an hrad::Error naming the file and the object ----------------------

TEST_CASE("gltf: a missing buffer file names the buffer and the path") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  const std::string path = dir.write("nobin.gltf", g.gltfTextWithBin("missing.bin"));
  expectError(path, {"buffers[0]", "missing.bin", "No such file"});
  // a .bin of the wrong size
  dir.write("short.bin", g.bin.substr(0, 10));
  const std::string p2 = dir.write("short.gltf", g.gltfTextWithBin("short.bin"));
  expectError(p2, {"buffers[0]", "has 10 bytes, but byteLength says"});
}

TEST_CASE("gltf: out-of-range accessors, buffer views and indices") {
  TempDir dir;
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["meshes"][1]["primitives"][0]["attributes"]["POSITION"] = 99;
    expectError(dir.write("a.gltf", g.gltfText()),
                {"meshes[1] 'light' primitives[0]", "POSITION", "accessor 99 is out of range"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["meshes"][0]["primitives"][0]["indices"] = 42;
    expectError(dir.write("b.gltf", g.gltfText()),
                {"meshes[0] 'floor' primitives[0]", "\"indices\" 42 is out of range"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["accessors"][0]["count"] = 400;  // the floor's positions run past their view
    expectError(
        dir.write("c.gltf", g.gltfText()),
        {"meshes[0] 'floor' primitives[0]", "accessors[0]", "run past the end of bufferViews[0]"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["bufferViews"][2]["byteLength"] = 100000;
    expectError(dir.write("d.gltf", g.gltfText()), {"bufferViews[2]", "lie outside buffers[0]"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    size_t bad = g.mesh("bad", {{0, 1, 0}, {1, 1, 0}, {0, 1, 1}}, {0, 1, 7}, 0);
    g.node({{"mesh", bad}});
    expectError(dir.write("e.gltf", g.gltfText()),
                {"meshes[2] 'bad' primitives[0]", "index 2 of its indices", "is 7, out of range",
                 "3 vertices"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["scenes"][0]["nodes"].push_back(17);
    expectError(dir.write("f.gltf", g.gltfText()), {"scenes[0]", "node 17 is out of range"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["meshes"][0]["primitives"][0]["material"] = 9;
    expectError(dir.write("g.gltf", g.gltfText()),
                {"meshes[0] 'floor' primitives[0]", "material 9 is out of range"});
  }
}

TEST_CASE("gltf: wrong accessor types") {
  TempDir dir;
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["accessors"][0]["type"] = "VEC2";
    expectError(dir.write("a.gltf", g.gltfText()),
                {"meshes[0] 'floor' primitives[0]: POSITION", "accessors[0]",
                 "expected a VEC3 accessor of FLOAT, got VEC2"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["accessors"][1]["componentType"] = 5126;  // float indices
    expectError(dir.write("b.gltf", g.gltfText()),
                {"meshes[0] 'floor' primitives[0]: indices", "accessors[1]",
                 "expected a SCALAR accessor of UNSIGNED_BYTE"});
  }
  {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["accessors"][0]["componentType"] = 1234;
    expectError(dir.write("c.gltf", g.gltfText()), {"accessors[0]", "unknown componentType 1234"});
  }
}

TEST_CASE("gltf: primitive modes that are not surfaces are refused") {
  TempDir dir;
  for (auto [mode, name] : {std::pair{0, "POINTS"}, {1, "LINES"}, {3, "LINE_STRIP"}}) {
    GltfBuilder g;
    g.lightAndFloor();
    g.doc["meshes"][1]["primitives"][0]["mode"] = mode;
    expectError(dir.write("m.gltf", g.gltfText()),
                {"meshes[1] 'light' primitives[0]", std::string("mode ") + name, "not a surface"});
  }
  GltfBuilder g;
  g.lightAndFloor();
  g.doc["meshes"][1]["primitives"][0]["mode"] = 9;
  expectError(dir.write("m9.gltf", g.gltfText()), {"unknown primitive mode 9"});
  g.doc["meshes"][1]["primitives"][0]["mode"] = 4;
  g.doc["meshes"][1]["primitives"][0].erase("indices");
  g.doc["accessors"][2]["count"] = 4;  // 4 vertices as TRIANGLES
  expectError(dir.write("m4.gltf", g.gltfText()), {"TRIANGLES with 4 vertices"});
}

TEST_CASE("gltf: bad JSON, a bad .glb and a bad hierarchy") {
  TempDir dir;
  GltfBuilder g;
  g.lightAndFloor();
  std::string text = g.gltfText();
  text.insert(text.find("\"nodes\""), "\"broken\" ");  // a key without its colon
  try {
    const std::string p = dir.write("syntax.gltf", text);
    loadScene(p);
    FAIL("loaded");
  } catch (const Error &e) {
    INFO(e.what());
    CHECK(e.loc().line > 1);
    CHECK(e.message().find("JSON syntax error") != std::string::npos);
  }
  expectError(dir.write("version.gltf", R"({"asset": {"version": "1.0"}})"),
              {"hrad reads glTF 2.0"});
  expectError(dir.write("notgltf.gltf", "[1, 2, 3]"), {"not a JSON object"});
  std::string deep = "{\"asset\": {\"version\": \"2.0\"}, \"extras\": ";
  for (int i = 0; i < 100; ++i) deep += "[";
  for (int i = 0; i < 100; ++i) deep += "]";
  expectError(dir.write("deep.gltf", deep + "}"), {"nested deeper than 64"});

  std::string glb = g.glb();
  expectError(dir.write("cut.glb", glb.substr(0, glb.size() / 2)), {"truncated .glb"});
  std::string shortHeader = glb;  // a length field below the header's own size (a fuzz finding)
  shortHeader[8] = 10, shortHeader[9] = shortHeader[10] = shortHeader[11] = 0;
  expectError(dir.write("short.glb", shortHeader), {"less than a header"});
  std::string noBin = glb;
  noBin.resize(20 + size_t(uint8_t(glb[12])) + size_t(uint8_t(glb[13])) * 256);
  noBin[8] = char(noBin.size() & 255), noBin[9] = char(noBin.size() >> 8);
  expectError(dir.write("nobin.glb", noBin), {"buffers[0]", "BIN chunk, but the file has none"});

  expectError(dir.write("empty.gltf", R"({"asset": {"version": "2.0"}})"),
              {"empty scene", "glTF triangles"});

  GltfBuilder cyc;
  cyc.lightAndFloor();
  cyc.doc["nodes"][0]["children"] = {1};
  cyc.doc["nodes"][1]["children"] = {0};
  expectError(dir.write("cycle.gltf", cyc.gltfText()), {"nodes[", "reached twice"});

  GltfBuilder req;
  req.lightAndFloor();
  req.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  expectError(dir.write("draco.gltf", req.gltfText()), {"KHR_draco_mesh_compression"});

  GltfBuilder lt;
  lt.lightAndFloor();
  lt.doc["nodes"][0]["extensions"] = {{"KHR_lights_punctual", {{"light", 3}}}};
  expectError(dir.write("light.gltf", lt.gltfText()), {"nodes[0] 'floor'", "KHR_lights_punctual"});
}

// ---- round trip ---------------------------------------------------------------------------

namespace {

// The faces of a scene as triangles (fans), with float32 positions: written as an OBJ and as
// glTF, both hold the same numbers.
struct Triangles {
  std::vector<Vec3> positions;
  std::vector<std::array<uint32_t, 3>> tris;
  std::vector<uint32_t> material;  // per triangle
};

Triangles triangulate(const Scene &s) {
  Triangles t;
  for (const Vec3 &p : s.input.positions) t.positions.push_back(Vec3(glm::vec3(p)));
  // grouped by material, as the glTF has them (one mesh per material): the same patch order
  for (uint32_t m = 0; m < s.materials.size(); ++m)
    for (const InputFace &f : s.input.faces)
      for (size_t k = 1; k + 1 < f.vertices.size() && f.material == m; ++k) {
        t.tris.push_back({f.vertices[0], f.vertices[k], f.vertices[k + 1]});
        t.material.push_back(f.material);
      }
  return t;
}

std::string writeObj(const TempDir &dir, const Scene &s, const Triangles &t) {
  std::ostringstream mtl, obj;
  mtl.precision(17);
  obj.precision(17);
  for (const Material &m : s.materials)
    mtl << "newmtl " << m.name << "\nKd " << m.reflectance.r << ' ' << m.reflectance.g << ' '
        << m.reflectance.b << "\nKe " << m.emission.r << ' ' << m.emission.g << ' ' << m.emission.b
        << "\n";
  dir.write("tri.mtl", mtl.str());
  obj << "mtllib tri.mtl\n";
  for (const Vec3 &p : t.positions) obj << "v " << p.x << ' ' << p.y << ' ' << p.z << "\n";
  for (size_t i = 0; i < t.tris.size(); ++i)
    obj << "o " << s.materials[t.material[i]].name << "\nusemtl " << s.materials[t.material[i]].name
        << "\nf " << t.tris[i][0] + 1 << ' ' << t.tris[i][1] + 1 << ' ' << t.tris[i][2] + 1 << "\n";
  return dir.write("tri.obj", obj.str());
}

// One mesh per material through hrad's glTF writer, emission as emissiveFactor (at most 1)
// times KHR_materials_emissive_strength
void writeGltf(const std::string &path, const Scene &s, const Triangles &t) {
  gltf::Buffer buffer;
  std::string pos;
  for (const Vec3 &p : t.positions) gltf::appendFloats(pos, p);
  const size_t posView = buffer.addView(pos, gltf::kArrayBuffer);
  json accessors = json::array(), meshes = json::array(), materials = json::array(),
       nodes = json::array(), roots = json::array();
  accessors.push_back(buffer.positions(posView, 0, t.positions.size()));
  for (size_t m = 0; m < s.materials.size(); ++m) {
    std::string idx;
    size_t n = 0;
    for (size_t i = 0; i < t.tris.size(); ++i)
      if (t.material[i] == m)
        for (uint32_t v : t.tris[i]) gltf::appendU32(idx, v), ++n;
    if (n == 0) continue;
    const size_t view = buffer.addView(idx, gltf::kElementArrayBuffer);
    accessors.push_back(gltf::accessor(view, 0, gltf::kUnsignedInt, n, "SCALAR"));
    const Material &mat = s.materials[m];
    json material = {
        {"name", mat.name},
        {"pbrMetallicRoughness",
         {{"baseColorFactor", {mat.reflectance.r, mat.reflectance.g, mat.reflectance.b, 1.0}},
          {"metallicFactor", 0.0}}}};
    const double strength = maxComponent(mat.emission);
    if (strength > 0.0) {
      material["emissiveFactor"] = {mat.emission.r / strength, mat.emission.g / strength,
                                    mat.emission.b / strength};
      material["extensions"] = {
          {"KHR_materials_emissive_strength", {{"emissiveStrength", strength}}}};
    }
    materials.push_back(material);
    meshes.push_back(gltf::triangleMesh(mat.name, {{"POSITION", 0}}, accessors.size() - 1,
                                        materials.size() - 1));
    nodes.push_back({{"mesh", meshes.size() - 1}, {"name", mat.name}});
    roots.push_back(nodes.size() - 1);
  }
  json doc = gltf::document("hrad test", json::object(), "scene", roots);
  doc["extensionsUsed"] = {"KHR_materials_emissive_strength"};
  doc["accessors"] = accessors;
  doc["meshes"] = meshes;
  doc["materials"] = materials;
  doc["nodes"] = nodes;
  gltf::write(doc, buffer, path);
}

std::vector<RGB> solve(const Scene &s) {
  SolverOptions o;
  o.eps = 5e-3;
  o.minArea = 1e-3;
  o.visibilitySamples = 2;
  o.tolerance = 1e-5;
  Solver solver(s, o);
  solver.solve();
  std::vector<RGB> out;
  for (uint32_t id = 0; id < s.patches.size(); ++id) out.push_back(solver.radiosity(id));
  return out;
}

}  // namespace

TEST_CASE("gltf: the Cornell box exported as glTF and .glb solves as the OBJ does") {
  TempDir dir;
  const Scene box = loadScene(test::sourceDir() + "/scenes/cornell-box/cornell_box.obj");
  const Triangles t = triangulate(box);
  const Scene obj = loadScene(writeObj(dir, box, t));
  const std::vector<RGB> expected = solve(obj);
  for (const char *name : {"box.gltf", "box.glb"}) {
    INFO(name);
    writeGltf(dir.path(name), box, t);
    const Scene g = loadScene(dir.path(name));
    REQUIRE(g.patches.size() == obj.patches.size());
    const std::vector<RGB> got = solve(g);
    double worst = 0.0;
    for (size_t i = 0; i < g.patches.size(); ++i) {
      CHECK(g.patches[i].vertices == obj.patches[i].vertices);
      CHECK(g.materialOf(g.patches[i]).name == obj.materialOf(obj.patches[i]).name);
      CHECK(g.objects[g.patches[i].object] == obj.objects[obj.patches[i].object]);
      for (int c = 0; c < 3; ++c) worst = std::max(worst, test::relDiff(got[i][c], expected[i][c]));
    }
    CHECK(worst < 1e-9);
  }
}

TEST_CASE("gltf: the fuzzer's seeds are valid scenes") {
  for (const char *seed : {"embedded.gltf", "binary.glb", "textured.gltf"}) {
    INFO(seed);
    const Scene s = loadScene(test::sourceDir() + "/fuzz/corpus/fuzz_gltf/" + seed);
    CHECK(s.input.faces.size() == 4);
    CHECK(s.luminaires.size() == 2);
    CHECK_FALSE(s.daylight.sun.has_value());  // its directional light is placed by no node
    CHECK(s.cameras.size() == 1);
    CHECK(s.input.uvs.size() == 4);
    CHECK(materialNamed(s, "white").diffuseMap.present() == (std::string(seed) == "textured.gltf"));
  }
}

TEST_CASE("gltf: base colour textures from a data URI, a buffer view and a file, cut-outs") {
  // a 2 x 2 RGBA PNG: white and black on top, half-transparent red and transparent green below
  const std::string png = test::fromBase64(
      "iVBORw0KGgoAAAANSUhEUgAAAAIAAAACCAYAAABytg0kAAAAFUlEQVR4nGP4DwQMDAz/gZChAUQAAFU/B3rdP+d2AAAA"
      "AElFTkSuQmCC");
  TempDir dir;
  dir.write("leaf.png", png);
  GltfBuilder g;
  g.lightAndFloor();
  const size_t view = g.view(png);
  g.doc["images"] = {{{"uri", "data:image/png;base64," + test::base64(png)}},
                     {{"bufferView", view}, {"mimeType", "image/png"}},
                     {{"uri", "leaf.png"}},
                     {{"uri", "missing.png"}}};
  g.doc["textures"] = {{{"source", 0}}, {{"source", 1}}, {{"source", 2}}, {{"source", 3}}};
  auto textured = [&](const std::string &name, int texture, json extra) {
    json m = {{"name", name},
              {"pbrMetallicRoughness",
               {{"baseColorFactor", {1, 1, 1, 0.8}}, {"baseColorTexture", {{"index", texture}}}}}};
    m.update(extra);
    return int(g.material(m));
  };
  const int a = textured("fromUri", 0, json::object());
  const int b = textured("fromView", 1, {{"alphaMode", "MASK"}, {"alphaCutoff", 0.4}});
  const int c = textured("fromFile", 2, json::object());
  const int d = textured("missing", 3, json::object());
  int k = 0;
  for (int m : {a, b, c, d}) {
    const double y = 0.5 + 0.1 * k++;
    std::string meshName = "m";  // appended, not operator+: GCC 12 -Wrestrict false positive
    meshName.append(std::to_string(m));
    size_t mesh =
        g.mesh(meshName, {{0, y, 0}, {1, y, 0}, {0, y, 1}}, {}, m, {{0, 0}, {1, 0}, {0, 1}});
    g.node({{"mesh", mesh}});
  }
  for (const std::string name : {"textured.gltf", "textured.glb"}) {
    INFO(name);
    const std::string path = dir.write(name, name == "textured.glb" ? g.glb() : g.gltfText());
    const Scene s = loadScene(path);
    const Material &ma = materialNamed(s, "fromUri"), &mb = materialNamed(s, "fromView"),
                   &mc = materialNamed(s, "fromFile"), &md = materialNamed(s, "missing");
    REQUIRE(ma.diffuseMap.present());
    REQUIRE(mb.diffuseMap.present());
    REQUIRE(mc.diffuseMap.present());
    CHECK_FALSE(md.diffuseMap.present());  // a warning, and the flat factor
    CHECK(countCode(s, "missing-texture") == 1);
    CHECK(s.textures[size_t(ma.diffuseMap.texture)].file == path + "#image0");
    CHECK(s.textures[size_t(mb.diffuseMap.texture)].file == path + "#image1");
    CHECK(s.textures[size_t(mc.diffuseMap.texture)].file == dir.path("leaf.png"));
    const Texture &t = s.textures[size_t(ma.diffuseMap.texture)];
    CHECK(t.width == 2);
    CHECK(t.height == 2);
    CHECK(t.hasAlpha);
    // a factor of 1 with a texture multiplies it as it is; without one (the image is missing)
    // it is clamped, with a warning
    CHECK(ma.reflectance == RGB(1.0));
    CHECK(md.reflectance == RGB(0.999));
    CHECK(countCode(s, "reflectance-range") == 1);  // 'missing'
    // MASK: coverage = 0.8 x texture alpha < 0.4 <=> texture alpha < 0.5
    CHECK_FALSE(ma.alphaFromDiffuse);
    CHECK(mb.alphaFromDiffuse);
    CHECK(test::relDiff(mb.alphaCutoff, 0.5) < 1e-15);
  }
}
