// glTF 2.0 files through tinygltf (its implementation is compiled here, without image decoding:
// images go to Loader::textureFromMemory/FromFile). Before tinygltf sees a file, a first pass
// over its JSON checks what tinygltf itself would follow unchecked or report without naming the
// object (buffer sizes, buffer view ranges, the accessors of indices); after it, the accessors of
// mesh primitives are checked against their views. Every failure is an hrad::Error naming the
// file and the object.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include "scene/gltf_load.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

namespace hrad::detail {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr int kMaxGltfJsonDepth = 64;

std::string quoted(const std::string &s) {
  return inQuotes(s, 80);
}

// %XX escapes of a URI reference, as tinygltf decodes them
std::string uriDecode(const std::string &uri) {
  std::string out;
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() &&
        std::isxdigit(static_cast<unsigned char>(uri[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(uri[i + 2]))) {
      out += static_cast<char>(std::stoi(uri.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

bool isDataUri(const std::string &uri) {
  return uri.rfind("data:", 0) == 0;
}

// A whole file, at most kMaxGltfBytes; `what` names it in messages ("glTF file", "buffers[0]").
std::vector<unsigned char> readWholeFile(const std::string &path, const FileLoc &loc,
                                         const std::string &what) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  auto fail = [&](const std::string &why) {
    throw Error(loc, what + ": cannot open " + inQuotes(path, 200) + ": " + why);
  };
  if (ec || !fs::exists(st)) fail(systemError(ENOENT));
  if (fs::is_directory(st)) fail("it is a directory");
  if (!fs::is_regular_file(st)) fail("not a regular file");
  const uintmax_t size = fs::file_size(path, ec);
  if (ec) fail(ec.message());
  if (size > kMaxGltfBytes) fail("larger than " + std::to_string(kMaxGltfBytes >> 20) + " MiB");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(systemError(errno ? errno : EACCES));
  std::vector<unsigned char> bytes(static_cast<size_t>(size));
  in.read(reinterpret_cast<char *>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (static_cast<size_t>(in.gcount()) != bytes.size()) fail("read error");
  return bytes;
}

// The file system as tinygltf sees it: only regular files, read with hrad's limits; each file
// read is recorded (Scene::inputFiles).
struct FsState {
  std::vector<std::string> read;
};

bool fsFileExists(const std::string &path, void *) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}
std::string fsExpand(const std::string &path, void *) {
  return path;
}
bool fsRead(std::vector<unsigned char> *out, std::string *err, const std::string &path,
            void *user) {
  try {
    *out = readWholeFile(path, FileLoc{path}, "file");
  } catch (const Error &e) {
    if (err) *err = e.message();
    return false;
  }
  static_cast<FsState *>(user)->read.push_back(path);
  return true;
}
bool fsWrite(std::string *err, const std::string &, const std::vector<unsigned char> &, void *) {
  if (err) *err = "writing is not supported";
  return false;
}

// Keeps an embedded image's encoded bytes for Loader::textureFromMemory.
bool keepImageBytes(tinygltf::Image *image, const int, std::string *, std::string *, int, int,
                    const unsigned char *bytes, int size, void *) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

// ---- the first pass, over the JSON ----------------------------------------------------------

// Deepest nesting of arrays and objects (tinygltf parses extras recursively).
int jsonDepth(const char *text, size_t size) {
  int depth = 0, deepest = 0;
  bool inString = false;
  for (size_t i = 0; i < size; ++i) {
    const char c = text[i];
    if (inString) {
      if (c == '\\')
        ++i;
      else if (c == '"')
        inString = false;
    } else if (c == '"') {
      inString = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

class FirstPass {
 public:
  FirstPass(const std::string &path, const json &doc, const std::string &baseDir, bool binary,
            size_t binSize)
      : path_(path), doc_(doc), baseDir_(baseDir), binary_(binary), binSize_(binSize) {}

  void run() {
    if (!doc_.is_object()) fail("the top level is not a JSON object");
    const json *asset = member(doc_, "asset");
    if (!asset || !asset->is_object()) fail("missing \"asset\" (not a glTF 2.0 file?)");
    const json *version = member(*asset, "version");
    if (!version || !version->is_string()) fail("asset: missing \"version\"");
    const std::string v = version->get<std::string>();
    if (v.rfind("2.", 0) != 0)
      fail("asset.version " + quoted(v) + ": hrad reads glTF 2.0 (1.0 files need converting)");
    checkBuffers();
    checkViews();
    checkImages();
    checkAccessors();
    checkIndices();
  }

 private:
  [[noreturn]] void fail(const std::string &message) const { throw Error(FileLoc{path_}, message); }
  static const json *member(const json &o, const char *key) {
    if (!o.is_object()) return nullptr;
    auto it = o.find(key);
    return it == o.end() ? nullptr : &*it;
  }
  const json &array(const char *key) const {
    static const json empty = json::array();
    const json *a = member(doc_, key);
    if (!a) return empty;
    if (!a->is_array()) fail(std::string("\"") + key + "\" is not an array");
    return *a;
  }
  std::string name(const char *arrayName, size_t i) const {
    const json &o = array(arrayName)[i];
    const json *n = member(o, "name");
    return gltfObject(arrayName, i, n && n->is_string() ? n->get<std::string>() : "");
  }
  // A non-negative integer member; nullopt if absent
  std::optional<uint64_t> count(const json &o, const char *key, const std::string &what) const {
    const json *v = member(o, key);
    if (!v) return std::nullopt;
    if (v->is_number_unsigned()) return v->get<uint64_t>();
    if (v->is_number_integer() && v->get<int64_t>() >= 0) return uint64_t(v->get<int64_t>());
    fail(what + ": \"" + key + "\" must be a non-negative integer, got " + v->dump().substr(0, 40));
  }
  std::optional<uint64_t> index(const json &o, const char *key, const std::string &what,
                                const char *target) const {
    auto i = count(o, key, what);
    if (i && *i >= array(target).size())
      fail(what + ": \"" + key + "\" " + std::to_string(*i) + " is out of range (the file has " +
           std::to_string(array(target).size()) + " " + target + ")");
    return i;
  }

  void checkBuffers() {
    const json &buffers = array("buffers");
    lengths_.resize(buffers.size());
    for (size_t i = 0; i < buffers.size(); ++i) {
      const json &b = buffers[i];
      const std::string what = name("buffers", i);
      if (!b.is_object()) fail(what + " is not an object");
      auto length = count(b, "byteLength", what);
      if (!length) fail(what + ": missing \"byteLength\"");
      lengths_[i] = *length;
      const json *uri = member(b, "uri");
      if (uri && !uri->is_string()) fail(what + ": \"uri\" is not a string");
      if (!uri) {
        if (!binary_ || i != 0)
          fail(what + " has no \"uri\" (only the first buffer of a .glb is its BIN chunk)");
        if (binSize_ == 0) fail(what + " is the .glb's BIN chunk, but the file has none");
        if (*length > binSize_)
          fail(what + ": byteLength " + std::to_string(*length) + " exceeds the BIN chunk (" +
               std::to_string(binSize_) + " bytes)");
        continue;
      }
      const std::string u = uri->get<std::string>();
      if (isDataUri(u)) continue;  // decoded (and its length checked) by tinygltf
      const std::string file = (fs::path(baseDir_) / uriDecode(u)).lexically_normal().string();
      std::error_code ec;
      if (!fs::is_regular_file(file, ec))
        fail(what + ": cannot open " + inQuotes(file, 200) + ": " +
             (fs::exists(file, ec) ? std::string("not a regular file") : systemError(ENOENT)));
      const uintmax_t size = fs::file_size(file, ec);
      if (!ec && size != *length)
        fail(what + ": " + inQuotes(file, 200) + " has " + std::to_string(size) +
             " bytes, but byteLength says " + std::to_string(*length));
    }
  }

  void checkViews() {
    const json &views = array("bufferViews");
    for (size_t i = 0; i < views.size(); ++i) {
      const json &v = views[i];
      const std::string what = name("bufferViews", i);
      if (!v.is_object()) fail(what + " is not an object");
      auto buffer = index(v, "buffer", what, "buffers");
      if (!buffer) fail(what + ": missing \"buffer\"");
      const uint64_t offset = count(v, "byteOffset", what).value_or(0);
      auto length = count(v, "byteLength", what);
      if (!length) fail(what + ": missing \"byteLength\"");
      const uint64_t have = lengths_[*buffer];
      if (offset > have || *length > have - offset)
        fail(what + ": bytes " + std::to_string(offset) + " to " +
             std::to_string(offset + *length) + " lie outside " + name("buffers", *buffer) + " (" +
             std::to_string(have) + " bytes)");
    }
  }

  void checkImages() {
    const json &images = array("images");
    for (size_t i = 0; i < images.size(); ++i)
      index(images[i], "bufferView", name("images", i), "bufferViews");
  }

  // (tinygltf refuses these without naming the accessor)
  void checkAccessors() {
    const json &accessors = array("accessors");
    static const char *const kTypes[] = {"SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"};
    for (size_t i = 0; i < accessors.size(); ++i) {
      const std::string what = name("accessors", i);
      const json &a = accessors[i];
      if (!a.is_object()) fail(what + " is not an object");
      auto component = count(a, "componentType", what);
      if (!component) fail(what + ": missing \"componentType\"");
      if (*component < 5120 || *component > 5126 || *component == 5124)
        fail(what + ": unknown componentType " + std::to_string(*component) +
             " (expected 5120, 5121, 5122, 5123, 5125 or 5126)");
      const json *type = member(a, "type");
      if (!type || !type->is_string() ||
          std::none_of(std::begin(kTypes), std::end(kTypes),
                       [&](const char *t) { return type->get<std::string>() == t; }))
        fail(what + ": \"type\" must be one of SCALAR, VEC2, VEC3, VEC4, MAT2, MAT3, MAT4");
      if (!count(a, "count", what)) fail(what + ": missing \"count\"");
      index(a, "bufferView", what, "bufferViews");
    }
  }

  // tinygltf requires the accessor of a primitive's indices to have a buffer view
  void checkIndices() {
    const json &meshes = array("meshes");
    for (size_t m = 0; m < meshes.size(); ++m) {
      const json *prims = member(meshes[m], "primitives");
      if (!prims || !prims->is_array()) continue;
      for (size_t p = 0; p < prims->size(); ++p) {
        const std::string what = name("meshes", m) + " primitives[" + std::to_string(p) + "]";
        auto acc = index((*prims)[p], "indices", what, "accessors");
        if (!acc) continue;
        const std::string accWhat = what + ": its indices, " + name("accessors", *acc);
        if (!index(array("accessors")[*acc], "bufferView", accWhat, "bufferViews"))
          fail(accWhat + ", have no bufferView");
      }
    }
  }

  const std::string &path_;
  const json &doc_;
  std::string baseDir_;
  bool binary_;
  size_t binSize_;
  std::vector<uint64_t> lengths_;
};

uint32_t le32(const unsigned char *p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

// The JSON text of a file, and the size of a .glb's BIN chunk.
struct Layout {
  bool binary = false;
  std::string_view text;
  size_t binSize = 0;
};

Layout layoutOf(const std::string &path, const std::vector<unsigned char> &bytes) {
  Layout l;
  const FileLoc loc{path};
  if (bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0) {
    l.binary = true;
    if (bytes.size() < 20)
      throw Error(loc, "truncated .glb: " + std::to_string(bytes.size()) + " bytes");
    const uint32_t version = le32(&bytes[4]), length = le32(&bytes[8]);
    if (version != 2)
      throw Error(loc, ".glb container version " + std::to_string(version) + " (hrad reads 2)");
    if (length < 20)
      throw Error(loc, ".glb: its header says the file has " + std::to_string(length) +
                           " bytes, less than a header and a chunk header");
    if (length > bytes.size())
      throw Error(loc, "truncated .glb: its header says " + std::to_string(length) +
                           " bytes, the file has " + std::to_string(bytes.size()));
    const uint32_t jsonLength = le32(&bytes[12]);
    if (std::memcmp(&bytes[16], "JSON", 4) != 0)
      throw Error(loc, ".glb: the first chunk is not the JSON chunk");
    if (jsonLength > length - 20)
      throw Error(loc, ".glb: the JSON chunk (" + std::to_string(jsonLength) +
                           " bytes) runs past the end of the file");
    l.text = std::string_view(reinterpret_cast<const char *>(&bytes[20]), jsonLength);
    const size_t next = 20 + size_t(jsonLength);
    if (next + 8 <= length && std::memcmp(&bytes[next + 4], "BIN\0", 4) == 0) {
      const uint32_t binLength = le32(&bytes[next]);
      if (binLength > length - next - 8)
        throw Error(loc, ".glb: the BIN chunk (" + std::to_string(binLength) +
                             " bytes) runs past the end of the file");
      l.binSize = binLength;
    }
  } else {
    l.text = std::string_view(reinterpret_cast<const char *>(bytes.data()), bytes.size());
  }
  return l;
}

json parseJsonText(const std::string &path, const Layout &l) {
  if (jsonDepth(l.text.data(), l.text.size()) > kMaxGltfJsonDepth)
    throw Error(FileLoc{path},
                "JSON nested deeper than " + std::to_string(kMaxGltfJsonDepth) + " levels");
  try {
    return json::parse(l.text.begin(), l.text.end());
  } catch (const json::parse_error &e) {
    // the line and column of the byte where parsing stopped
    int line = 1, column = 1;
    for (size_t i = 0; i + 1 < e.byte && i < l.text.size(); ++i) {
      if (l.text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    std::string what = e.what();
    const size_t colon = what.find(": ", what.find("parse error"));
    if (colon != std::string::npos) what.erase(0, colon + 2);
    if (l.binary)
      throw Error(FileLoc{path},
                  "the .glb's JSON chunk, line " + std::to_string(line) + ": JSON " + what);
    throw Error(FileLoc{path, line, column}, "JSON " + what);
  }
}

// ---- after tinygltf: the accessors of mesh primitives ----------------------------------------

void checkAccessor(const tinygltf::Model &model, size_t a, const std::string &where,
                   const std::string &path) {
  const tinygltf::Accessor &acc = model.accessors[a];
  const std::string what = where + gltfObject("accessors", a, acc.name);
  auto fail = [&](const std::string &m) { throw Error(FileLoc{path}, what + ": " + m); };
  const int componentSize = tinygltf::GetComponentSizeInBytes(uint32_t(acc.componentType));
  const int components = tinygltf::GetNumComponentsInType(uint32_t(acc.type));
  if (componentSize <= 0 || acc.componentType == TINYGLTF_COMPONENT_TYPE_DOUBLE)
    fail("unknown componentType " + std::to_string(acc.componentType));
  if (components <= 0) fail("unknown type");
  if (acc.sparse.isSparse) fail("sparse accessors are not supported");
  const size_t element = size_t(componentSize) * size_t(components);
  if (acc.bufferView < 0) {  // zeros
    if (acc.count > kMaxGltfBytes / element)
      fail(std::to_string(acc.count) + " elements without a bufferView: more than a file holds");
    return;
  }
  if (size_t(acc.bufferView) >= model.bufferViews.size())
    fail("bufferView " + std::to_string(acc.bufferView) + " is out of range (the file has " +
         std::to_string(model.bufferViews.size()) + ")");
  const tinygltf::BufferView &view = model.bufferViews[size_t(acc.bufferView)];
  const size_t stride = view.byteStride ? view.byteStride : element;
  if (stride < element)
    fail("its bufferView's byteStride " + std::to_string(stride) + " is less than an element (" +
         std::to_string(element) + " bytes)");
  if (acc.count == 0) return;
  const size_t avail = view.byteLength;
  bool fits = acc.byteOffset <= avail && element <= avail - acc.byteOffset &&
              (acc.count - 1) <= (avail - acc.byteOffset - element) / stride;
  if (!fits)
    fail(std::to_string(acc.count) + " elements from byte " + std::to_string(acc.byteOffset) +
         " (stride " + std::to_string(stride) + ") run past the end of " +
         gltfObject("bufferViews", size_t(acc.bufferView), view.name) + " (" +
         std::to_string(avail) + " bytes)");
  // (the view lies in its buffer: checked before tinygltf read the buffers, and again here)
  if (size_t(view.buffer) >= model.buffers.size() ||
      view.byteOffset > model.buffers[size_t(view.buffer)].data.size() ||
      view.byteLength > model.buffers[size_t(view.buffer)].data.size() - view.byteOffset)
    fail("its bufferView lies outside its buffer");
}

void checkDocument(const tinygltf::Model &model, const std::string &path) {
  auto fail = [&](const std::string &m) { throw Error(FileLoc{path}, m); };
  for (size_t m = 0; m < model.meshes.size(); ++m) {
    const tinygltf::Mesh &mesh = model.meshes[m];
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      const tinygltf::Primitive &prim = mesh.primitives[p];
      const std::string where =
          gltfObject("meshes", m, mesh.name) + " primitives[" + std::to_string(p) + "]: ";
      for (const auto &[attribute, a] : prim.attributes) {
        if (a < 0 || size_t(a) >= model.accessors.size())
          fail(where + "attribute " + attribute + ": accessor " + std::to_string(a) +
               " is out of range (the file has " + std::to_string(model.accessors.size()) + ")");
        checkAccessor(model, size_t(a), where + attribute + ", ", path);
      }
      if (prim.indices >= 0) checkAccessor(model, size_t(prim.indices), where + "indices, ", path);
      if (prim.material >= 0 && size_t(prim.material) >= model.materials.size())
        fail(where + "material " + std::to_string(prim.material) +
             " is out of range (the file has " + std::to_string(model.materials.size()) + ")");
    }
  }
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    const tinygltf::Node &node = model.nodes[n];
    const std::string what = gltfObject("nodes", n, node.name);
    if (node.mesh >= 0 && size_t(node.mesh) >= model.meshes.size())
      fail(what + ": mesh " + std::to_string(node.mesh) + " is out of range (the file has " +
           std::to_string(model.meshes.size()) + ")");
    if (node.camera >= 0 && size_t(node.camera) >= model.cameras.size())
      fail(what + ": camera " + std::to_string(node.camera) + " is out of range (the file has " +
           std::to_string(model.cameras.size()) + ")");
    for (int c : node.children)
      if (c < 0 || size_t(c) >= model.nodes.size())
        fail(what + ": child " + std::to_string(c) + " is out of range (the file has " +
             std::to_string(model.nodes.size()) + " nodes)");
    if (!node.matrix.empty() && node.matrix.size() != 16)
      fail(what + ": \"matrix\" needs 16 numbers, got " + std::to_string(node.matrix.size()));
    if (!node.rotation.empty() && node.rotation.size() != 4)
      fail(what + ": \"rotation\" needs 4 numbers, got " + std::to_string(node.rotation.size()));
    if (!node.scale.empty() && node.scale.size() != 3)
      fail(what + ": \"scale\" needs 3 numbers, got " + std::to_string(node.scale.size()));
    if (!node.translation.empty() && node.translation.size() != 3)
      fail(what + ": \"translation\" needs 3 numbers, got " +
           std::to_string(node.translation.size()));
  }
  for (size_t s = 0; s < model.scenes.size(); ++s)
    for (int n : model.scenes[s].nodes)
      if (n < 0 || size_t(n) >= model.nodes.size())
        fail(gltfObject("scenes", s, model.scenes[s].name) + ": node " + std::to_string(n) +
             " is out of range (the file has " + std::to_string(model.nodes.size()) + ")");
  if (model.defaultScene >= 0 && size_t(model.defaultScene) >= model.scenes.size())
    fail("\"scene\" " + std::to_string(model.defaultScene) + " is out of range (the file has " +
         std::to_string(model.scenes.size()) + " scenes)");
  for (size_t t = 0; t < model.textures.size(); ++t) {
    const tinygltf::Texture &tex = model.textures[t];
    if (tex.source >= 0 && size_t(tex.source) >= model.images.size())
      fail(gltfObject("textures", t, tex.name) + ": source " + std::to_string(tex.source) +
           " is out of range (the file has " + std::to_string(model.images.size()) + " images)");
  }
}

}  // namespace

std::string gltfObject(const char *array, size_t index, const std::string &name) {
  std::string s = std::string(array) + "[" + std::to_string(index) + "]";
  return name.empty() ? s : s + " " + inQuotes(name, 60);
}

std::string gltfUriPath(const std::string &gltfPath, const std::string &uri) {
  return (fs::path(gltfPath).parent_path() / uriDecode(uri)).lexically_normal().string();
}

tinygltf::Model loadGltfDocument(Loader &loader, const std::string &path) {
  const std::vector<unsigned char> bytes = readWholeFile(path, FileLoc{path}, "glTF file");
  const Layout layout = layoutOf(path, bytes);
  std::string baseDir = fs::path(path).parent_path().string();
  if (baseDir.empty()) baseDir = ".";
  {
    const json doc = parseJsonText(path, layout);
    FirstPass(path, doc, baseDir, layout.binary, layout.binSize).run();
  }

  FsState fsState;
  tinygltf::TinyGLTF reader;
  reader.SetFsCallbacks({&fsFileExists, &fsExpand, &fsRead, &fsWrite, &fsState});
  reader.SetImageLoader(&keepImageBytes, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const bool ok =
      layout.binary
          ? reader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                        static_cast<unsigned int>(bytes.size()), baseDir)
          : reader.LoadASCIIFromString(&model, &err, &warn, layout.text.data(),
                                       static_cast<unsigned int>(layout.text.size()), baseDir);
  for (const std::string &f : fsState.read) loader.scene.inputFiles.push_back(f);
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    std::replace(err.begin(), err.end(), '\n', ';');
    throw Error(FileLoc{path},
                "not a valid glTF file: " + (err.empty() ? "(no reason given)" : err));
  }
  checkDocument(model, path);
  while (!warn.empty() && (warn.back() == '\n' || warn.back() == ' ')) warn.pop_back();
  if (!warn.empty()) {
    std::replace(warn.begin(), warn.end(), '\n', ';');
    loader.diagnose(Severity::Info, "gltf-reader-note", "tinygltf: " + warn.substr(0, 400),
                    FileLoc{path});
  }
  return model;
}

std::vector<double> readAccessor(const tinygltf::Model &model, size_t a) {
  const tinygltf::Accessor &acc = model.accessors[a];
  const int components = tinygltf::GetNumComponentsInType(uint32_t(acc.type));
  const int componentSize = tinygltf::GetComponentSizeInBytes(uint32_t(acc.componentType));
  std::vector<double> out(acc.count * size_t(components), 0.0);
  if (acc.bufferView < 0) return out;
  const tinygltf::BufferView &view = model.bufferViews[size_t(acc.bufferView)];
  const unsigned char *base =
      model.buffers[size_t(view.buffer)].data.data() + view.byteOffset + acc.byteOffset;
  const size_t element = size_t(componentSize) * size_t(components);
  const size_t stride = view.byteStride ? view.byteStride : element;
  for (size_t i = 0; i < acc.count; ++i) {
    const unsigned char *e = base + i * stride;
    for (int k = 0; k < components; ++k) {
      const unsigned char *c = e + size_t(k) * size_t(componentSize);
      double v = 0.0;
      switch (acc.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: {
          float f;
          std::memcpy(&f, c, 4);
          v = f;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
          uint32_t u;
          std::memcpy(&u, c, 4);
          v = acc.normalized ? u / 4294967295.0 : u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_INT: {
          int32_t s;
          std::memcpy(&s, c, 4);
          v = acc.normalized ? std::max(s / 2147483647.0, -1.0) : s;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t u;
          std::memcpy(&u, c, 2);
          v = acc.normalized ? u / 65535.0 : u;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_SHORT: {
          int16_t s;
          std::memcpy(&s, c, 2);
          v = acc.normalized ? std::max(s / 32767.0, -1.0) : s;
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          v = acc.normalized ? c[0] / 255.0 : c[0];
          break;
        case TINYGLTF_COMPONENT_TYPE_BYTE: {
          const auto s = static_cast<int8_t>(c[0]);
          v = acc.normalized ? std::max(s / 127.0, -1.0) : s;
          break;
        }
        default:
          break;
      }
      out[i * size_t(components) + size_t(k)] = v;
    }
  }
  return out;
}

}  // namespace hrad::detail
