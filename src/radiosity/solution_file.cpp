#include "radiosity/solution_file.h"

#include "core/atomic_file.h"
#include "core/error.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace hrad {

namespace {

constexpr char kMagic[8] = {'H', 'R', 'A', 'D', 'S', 'O', 'L', '\0'};
constexpr size_t kHeaderBytes = 24, kSectionHeaderBytes = 24;
constexpr const char *kSections[] = {"META", "ELEM", "REGN", "LINK", "RADI"};
constexpr uint32_t kSectionCount = 5;

uint64_t fnv1a(const char *data, size_t n, uint64_t h = 0xcbf29ce484222325ull) {
  for (size_t i = 0; i < n; ++i) {
    h ^= uint8_t(data[i]);
    h *= 0x100000001b3ull;
  }
  return h;
}

// Little-endian encoder.
class Writer {
 public:
  void u8(uint8_t v) { buf_.push_back(char(v)); }
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) buf_.push_back(char((v >> (8 * i)) & 0xff));
  }
  void u64(uint64_t v) {
    for (int i = 0; i < 8; ++i) buf_.push_back(char((v >> (8 * i)) & 0xff));
  }
  void i32(int32_t v) { u32(uint32_t(v)); }
  void f32(float v) { u32(std::bit_cast<uint32_t>(v)); }
  void f64(double v) { u64(std::bit_cast<uint64_t>(v)); }
  void rgb(const RGB &c) { f64(c.r), f64(c.g), f64(c.b); }
  void vec2(const Vec2 &v) { f64(v.x), f64(v.y); }
  void str(const std::string &s) {
    u32(uint32_t(s.size()));
    buf_ += s;
  }
  void bytes(const std::string &s) { buf_ += s; }
  std::string &data() { return buf_; }

 private:
  std::string buf_;
};

// Bounds-checked little-endian decoder over one section's payload.
class Reader {
 public:
  Reader(const char *data, size_t n, const std::string &path, const char *section)
      : p_(data), n_(n), path_(path), section_(section) {}
  uint8_t u8() { return uint8_t(*take(1)); }
  uint32_t u32() {
    const char *s = take(4);
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(s[i])) << (8 * i);
    return v;
  }
  uint64_t u64() {
    const char *s = take(8);
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t(uint8_t(s[i])) << (8 * i);
    return v;
  }
  int32_t i32() { return int32_t(u32()); }
  float f32() { return std::bit_cast<float>(u32()); }
  double f64() { return std::bit_cast<double>(u64()); }
  RGB rgb() {
    double r = f64(), g = f64(), b = f64();
    return RGB(r, g, b);
  }
  Vec2 vec2() {
    double x = f64(), y = f64();
    return Vec2(x, y);
  }
  std::string str() {
    uint32_t n = u32();
    return std::string(take(n), n);
  }
  // A count of items of at least `itemBytes` each that must fit in the rest of the payload.
  size_t count(size_t itemBytes) {
    uint64_t n = u64();
    if (itemBytes > 0 && n > (n_ - pos_) / itemBytes)
      fail("count " + std::to_string(n) + " too large");
    return size_t(n);
  }
  void end() {
    if (pos_ != n_) fail(std::to_string(n_ - pos_) + " unread bytes at the end");
  }
  [[noreturn]] void fail(const std::string &what) const {
    throw Error(FileLoc{path_}, std::string("section ") + section_ + " is malformed: " + what);
  }

 private:
  const char *take(size_t k) {
    if (k > n_ - pos_) fail("ends early");
    const char *s = p_ + pos_;
    pos_ += k;
    return s;
  }
  const char *p_;
  size_t n_, pos_ = 0;
  std::string path_;
  const char *section_;
};

}  // namespace

struct SolutionFile::Contents {
  std::string scenePath;
  uint64_t sceneHash = 0;
  uint32_t patchCount = 0, materialCount = 0;
  SolverOptions options;
  double emittedLuminance = 0.0, minArea = 0.0;
  SolveStats stats;
  EnergyBalance energy;
  std::vector<Element> elements;
  std::vector<mesh::Region> regions;
  std::vector<Link> links;
  std::vector<uint32_t> linkOffset;
  uint32_t clusterNodes = 0;
  std::vector<ClusterLink> clusterLinks;
  std::vector<RGB> B, H, Hleaf;
  std::vector<double> FleafSum, spread;
  std::vector<int8_t> enclosed;
  std::vector<RGB> emission, reflectance;
};

uint64_t scenePatchHash(const Scene &scene) {
  Writer w;
  w.u64(scene.patches.size());
  for (const Patch &p : scene.patches) {
    w.u32(p.material), w.u8(p.reversed), w.u32(uint32_t(p.vertices.size()));
    for (const Vec3 &v : p.vertices) w.f64(v.x), w.f64(v.y), w.f64(v.z);
  }
  w.u64(scene.materials.size());
  for (const Material &m : scene.materials) w.str(m.name), w.rgb(m.reflectance), w.u8(m.twoSided);
  return fnv1a(w.data().data(), w.data().size());
}

std::string SolutionFile::encode(const Solver &s) {
  const Hierarchy &h = s.hierarchy_;
  const Scene &scene = *s.scene_;
  const size_t n = h.size();
  Writer sec[kSectionCount];

  // META: scene identity, options, statistics
  Writer &meta = sec[0];
  std::string path = scene.path.empty()
                         ? std::string()
                         : std::filesystem::absolute(scene.path).lexically_normal().string();
  meta.str(path);
  meta.u64(scenePatchHash(scene));
  meta.u32(uint32_t(scene.patches.size())), meta.u32(uint32_t(scene.materials.size()));
  const SolverOptions &o = s.options_;
  meta.f64(o.eps), meta.f64(o.minArea), meta.u32(uint32_t(o.oracle));
  meta.i32(o.visibilitySamples), meta.f64(o.tolerance), meta.u8(o.normalizeEnclosed);
  meta.i32(o.maxRefinePasses), meta.i32(o.maxIterations);
  meta.f64(s.emittedLuminance_), meta.f64(s.minArea_);
  const SolveStats &st = s.stats_;
  meta.f64(st.secondsLinking), meta.f64(st.secondsSolving), meta.f64(st.secondsTotal);
  meta.u64(st.rays), meta.u64(st.linkEstimates), meta.i32(st.refinePasses), meta.i32(st.iterations),
      meta.u8(st.converged), meta.u8(st.cancelled);
  meta.rgb(s.energy_.emitted), meta.rgb(s.energy_.absorbed), meta.rgb(s.energy_.escaped),
      meta.rgb(s.energy_.unconverged);

  // ELEM
  Writer &elem = sec[1];
  elem.u64(n);
  for (uint32_t id = 0; id < n; ++id) {
    const Element &e = h[id];
    elem.vec2(e.cell.lo), elem.vec2(e.cell.hi);
    elem.f64(e.centroid.x), elem.f64(e.centroid.y), elem.f64(e.centroid.z), elem.f64(e.area);
    elem.u32(e.patch), elem.u32(e.parent), elem.u32(e.firstChild), elem.u32(e.region);
    elem.u8(e.childCount), elem.u8(e.depth), elem.u8(uint8_t(e.reason));
  }

  // REGN
  Writer &regn = sec[2];
  regn.u64(h.regions_.size());
  for (const mesh::Region &r : h.regions_) {
    regn.u64(r.rings.size());
    for (const mesh::Ring &ring : r.rings) {
      regn.u64(ring.size());
      for (const Vec2 &q : ring) regn.vec2(q);
    }
    regn.u64(r.triangles.size());
    for (const mesh::Triangle2 &t : r.triangles) regn.vec2(t[0]), regn.vec2(t[1]), regn.vec2(t[2]);
    regn.f64(r.area);
  }

  // LINK
  Writer &link = sec[3];
  link.u64(s.links_.size());
  for (const Link &l : s.links_)
    link.u32(l.receiver), link.u32(l.source), link.f32(l.F), link.f32(l.kernelSpread),
        link.f32(l.visibilitySpread), link.f32(l.slopeX), link.f32(l.slopeY),
        link.f32(l.sourceSlopeX), link.f32(l.sourceSlopeY);
  link.u64(s.linkOffset_.size());
  for (uint32_t v : s.linkOffset_) link.u32(v);
  // Version 3: the cluster links (the tree is rebuilt from the scene; its size is checked)
  link.u8(s.options_.clusters);
  link.u32(uint32_t(s.clusters_.size()));
  link.u64(s.clusterLinks_.size());
  for (const ClusterLink &l : s.clusterLinks_)
    link.u32(l.receiver), link.u32(l.source), link.f32(l.visibility),
        link.f32(l.geometricVisibility), link.f32(l.scale);

  // RADI
  Writer &radi = sec[4];
  radi.u64(n);
  for (uint32_t id = 0; id < n; ++id) {
    radi.rgb(s.B_[id]), radi.rgb(s.H_[id]), radi.rgb(s.Hleaf_[id]);
    radi.f64(s.FleafSum_[id]), radi.f64(s.spread_[id]);
    radi.u8(uint8_t(s.enclosed_[id]));
  }
  radi.u64(s.emission_.size());
  for (size_t p = 0; p < s.emission_.size(); ++p)
    radi.rgb(s.emission_[p]), radi.rgb(s.reflectance_[p]);

  // Header, then each section framed with its size and checksum
  Writer out;
  out.bytes(std::string(kMagic, 8));
  out.u32(kVersion), out.u32(0), out.u32(kSectionCount), out.u32(0);
  for (uint32_t k = 0; k < kSectionCount; ++k) {
    const std::string &payload = sec[k].data();
    out.bytes(std::string(kSections[k], 4));
    out.u32(0);
    out.u64(payload.size());
    out.u64(fnv1a(payload.data(), payload.size()));
    out.bytes(payload);
  }
  return std::move(out.data());
}

std::unique_ptr<SolutionFile::Contents> SolutionFile::decode(const std::string &bytes,
                                                             const std::string &path) {
  auto fail = [&](const std::string &what) { throw Error(FileLoc{path}, what); };
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    fail("not an hrad solution file (no HRADSOL magic at the start)");
  if (bytes.size() < kHeaderBytes)
    fail("truncated solution file: " + std::to_string(bytes.size()) +
         " bytes, shorter than the 24-byte header");
  Reader header(bytes.data() + 8, kHeaderBytes - 8, path, "header");
  uint32_t version = header.u32(), flags = header.u32(), count = header.u32(),
           reserved = header.u32();
  if (version > kVersion)
    fail("solution file format version " + std::to_string(version) +
         " is newer than this hrad reads (up to " + std::to_string(kVersion) + "): update hrad");
  if (version == 0) fail("corrupt solution file: format version 0");
  // Version 1 links carried no slopes: its radiosities belong to another transfer operator.
  // Version 2 had no cluster links (its solutions linked every pair of patches).
  if (version < 2)
    fail("solution file format version " + std::to_string(version) +
         " was written by an older hrad (its links lack the transfer slopes): solve the scene "
         "again");
  if (flags != 0 || reserved != 0) fail("corrupt solution file header (reserved fields not zero)");
  if (count != kSectionCount)
    fail("corrupt solution file header: " + std::to_string(count) + " sections, expected " +
         std::to_string(kSectionCount));

  // Section framing and checksums
  const char *payloads[kSectionCount];
  size_t sizes[kSectionCount];
  size_t pos = kHeaderBytes;
  for (uint32_t k = 0; k < kSectionCount; ++k) {
    const std::string name = kSections[k];
    if (bytes.size() - pos < kSectionHeaderBytes)
      fail("truncated solution file: it ends in the header of section " + name + " (" +
           std::to_string(bytes.size()) + " bytes)");
    if (std::memcmp(bytes.data() + pos, name.data(), 4) != 0)
      fail("corrupt solution file: expected section " + name + " at byte " + std::to_string(pos));
    Reader sh(bytes.data() + pos + 4, kSectionHeaderBytes - 4, path, name.c_str());
    uint32_t zero = sh.u32();
    uint64_t size = sh.u64(), sum = sh.u64();
    if (zero != 0) fail("corrupt solution file: reserved field of section " + name + " not zero");
    pos += kSectionHeaderBytes;
    if (size > bytes.size() - pos)
      fail("truncated solution file: section " + name + " needs " + std::to_string(size) +
           " bytes at byte " + std::to_string(pos) + ", the file has " +
           std::to_string(bytes.size()));
    if (fnv1a(bytes.data() + pos, size_t(size)) != sum)
      fail("corrupt solution file: checksum mismatch in section " + name);
    payloads[k] = bytes.data() + pos;
    sizes[k] = size_t(size);
    pos += size_t(size);
  }
  if (pos != bytes.size())
    fail("corrupt solution file: " + std::to_string(bytes.size() - pos) +
         " unexpected bytes after the last section");

  // Payloads, each read to its exact end
  auto c = std::make_unique<Contents>();
  {
    Reader r(payloads[0], sizes[0], path, "META");
    c->scenePath = r.str();
    c->sceneHash = r.u64();
    c->patchCount = r.u32(), c->materialCount = r.u32();
    SolverOptions &o = c->options;
    o.eps = r.f64(), o.minArea = r.f64();
    uint32_t oracle = r.u32();
    if (oracle > uint32_t(OracleKind::BFA)) r.fail("unknown oracle " + std::to_string(oracle));
    o.oracle = OracleKind(oracle);
    o.visibilitySamples = r.i32(), o.tolerance = r.f64(), o.normalizeEnclosed = r.u8() != 0;
    o.maxRefinePasses = r.i32(), o.maxIterations = r.i32();
    c->emittedLuminance = r.f64(), c->minArea = r.f64();
    SolveStats &st = c->stats;
    st.secondsLinking = r.f64(), st.secondsSolving = r.f64(), st.secondsTotal = r.f64();
    st.rays = r.u64(), st.linkEstimates = r.u64(), st.refinePasses = r.i32();
    st.iterations = r.i32(), st.converged = r.u8() != 0, st.cancelled = r.u8() != 0;
    c->energy.emitted = r.rgb(), c->energy.absorbed = r.rgb(), c->energy.escaped = r.rgb();
    c->energy.unconverged = r.rgb();
    r.end();
  }
  {
    Reader r(payloads[1], sizes[1], path, "ELEM");
    c->elements.resize(r.count(83));
    for (Element &e : c->elements) {
      e.cell.lo = r.vec2(), e.cell.hi = r.vec2();
      double x = r.f64(), y = r.f64(), z = r.f64();
      e.centroid = Vec3(x, y, z);
      e.area = r.f64();
      e.patch = r.u32(), e.parent = r.u32(), e.firstChild = r.u32(), e.region = r.u32();
      e.childCount = r.u8(), e.depth = r.u8();
      uint8_t reason = r.u8();
      if (reason > uint8_t(RefineReason::MinArea)) r.fail("unknown refinement reason");
      e.reason = RefineReason(reason);
    }
    r.end();
  }
  {
    Reader r(payloads[2], sizes[2], path, "REGN");
    c->regions.resize(r.count(24));
    for (mesh::Region &g : c->regions) {
      g.rings.resize(r.count(8));
      for (mesh::Ring &ring : g.rings) {
        ring.resize(r.count(16));
        for (Vec2 &q : ring) q = r.vec2();
      }
      g.triangles.resize(r.count(48));
      for (mesh::Triangle2 &t : g.triangles) t[0] = r.vec2(), t[1] = r.vec2(), t[2] = r.vec2();
      g.area = r.f64();
    }
    r.end();
  }
  {
    Reader r(payloads[3], sizes[3], path, "LINK");
    c->links.resize(r.count(36));
    for (Link &l : c->links) {
      l.receiver = r.u32(), l.source = r.u32();
      l.F = r.f32(), l.kernelSpread = r.f32(), l.visibilitySpread = r.f32();
      l.slopeX = r.f32(), l.slopeY = r.f32();
      l.sourceSlopeX = r.f32(), l.sourceSlopeY = r.f32();
    }
    c->linkOffset.resize(r.count(4));
    for (uint32_t &v : c->linkOffset) v = r.u32();
    c->options.clusters = false;
    if (version >= 3) {
      c->options.clusters = r.u8() != 0;
      c->clusterNodes = r.u32();
      c->clusterLinks.resize(r.count(20));
      for (ClusterLink &l : c->clusterLinks) {
        l.receiver = r.u32(), l.source = r.u32(), l.visibility = r.f32();
        l.geometricVisibility = r.f32(), l.scale = r.f32();
        if (!(l.visibility >= 0.0f && l.visibility <= 1.0f && l.geometricVisibility >= 0.0f &&
              l.geometricVisibility <= 1.0f))
          r.fail("a cluster link's visibility is not in [0, 1]");
        if (!(l.scale >= 0.0f && std::isfinite(l.scale)))
          r.fail("a cluster link's kernel scale is not a finite non-negative number");
      }
      // Version 3 cluster links scaled the far field taken at their pieces' centers: with
      // this hrad's first-order pieces their form factors would not sum to the closed form
      if (version == 3 && !c->clusterLinks.empty())
        fail(
            "solution file format version 3 was written by an older hrad whose cluster links "
            "take another far field: solve the scene again");
    }
    r.end();
  }
  {
    Reader r(payloads[4], sizes[4], path, "RADI");
    size_t n = r.count(89);
    c->B.resize(n), c->H.resize(n), c->Hleaf.resize(n);
    c->FleafSum.resize(n), c->spread.resize(n), c->enclosed.resize(n);
    for (size_t id = 0; id < n; ++id) {
      c->B[id] = r.rgb(), c->H[id] = r.rgb(), c->Hleaf[id] = r.rgb();
      c->FleafSum[id] = r.f64(), c->spread[id] = r.f64();
      c->enclosed[id] = int8_t(r.u8());
    }
    size_t np = r.count(48);
    c->emission.resize(np), c->reflectance.resize(np);
    for (size_t p = 0; p < np; ++p) c->emission[p] = r.rgb(), c->reflectance[p] = r.rgb();
    r.end();
  }

  // Structure: ids in range, parents before children, arrays of matching sizes
  const size_t n = c->elements.size();
  auto bad = [&](const std::string &what) { fail("inconsistent solution file: " + what); };
  if (n < c->patchCount) bad("fewer elements than patches");
  for (uint32_t id = 0; id < n; ++id) {
    const Element &e = c->elements[id];
    bool root = id < c->patchCount;
    if (e.patch >= c->patchCount || (root && (e.patch != id || e.parent != kInvalidId)) ||
        (!root && (e.parent >= id || c->elements[e.parent].patch != e.patch)))
      bad("element " + std::to_string(id) + " has a bad patch or parent");
    if (e.childCount > 0 &&
        (e.firstChild <= id || e.firstChild >= n || size_t(e.firstChild) + e.childCount > n))
      bad("element " + std::to_string(id) + " has bad children");
    if (e.region != kInvalidId && e.region >= c->regions.size())
      bad("element " + std::to_string(id) + " has a bad region");
    if (!(e.area > 0.0) || !std::isfinite(e.area))
      bad("element " + std::to_string(id) + " has a bad area");
  }
  for (const Link &l : c->links)
    if (l.receiver >= n || l.source >= n) bad("a link refers to a missing element");
  if (c->linkOffset.size() != n + 1 || c->linkOffset[0] != 0 || c->linkOffset[n] != c->links.size())
    bad("link index does not match the links");
  for (uint32_t id = 0; id < n; ++id) {
    if (c->linkOffset[id] > c->linkOffset[id + 1]) bad("link index is not sorted");
    for (uint32_t k = c->linkOffset[id]; k < c->linkOffset[id + 1]; ++k)
      if (c->links[k].receiver != id) bad("link index does not match the links");
  }
  if (c->B.size() != n) bad("radiosity arrays do not match the elements");
  if (c->emission.size() != c->patchCount) bad("per-patch arrays do not match the patches");
  return c;
}

std::string SolutionFile::scenePath(const Contents &c) {
  return c.scenePath;
}

std::unique_ptr<Solver> SolutionFile::restore(const Contents &c, const Scene &scene,
                                              std::atomic<bool> *cancel, const std::string &path) {
  uint64_t hash = scenePatchHash(scene);
  if (scene.patches.size() != c.patchCount || hash != c.sceneHash) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%016llx, saved for %016llx", (unsigned long long)hash,
                  (unsigned long long)c.sceneHash);
    throw Error(FileLoc{path},
                "the scene '" + scene.path + "' has changed since the solution was saved (" +
                    std::to_string(scene.patches.size()) + " patches hashing to " + buf + ", " +
                    std::to_string(c.patchCount) + " patches): solve it again");
  }
  // A solver built on the scene (visibility, root elements), then the saved state over it
  SolverOptions options = c.options;
  options.cancel = cancel;
  auto solver = std::make_unique<Solver>(scene, options);
  Solver &s = *solver;
  s.hierarchy_.elements_ = c.elements;
  s.hierarchy_.regions_ = c.regions;
  s.links_ = c.links;
  s.linkOffset_ = c.linkOffset;
  if (!c.clusterLinks.empty()) {
    const ClusterTree &tree = s.clusters_;
    if (c.clusterNodes != tree.size())
      throw Error(FileLoc{path}, "inconsistent solution file: " + std::to_string(c.clusterNodes) +
                                     " cluster nodes saved, the scene builds " +
                                     std::to_string(tree.size()));
    for (const ClusterLink &l : c.clusterLinks)
      if (l.receiver >= tree.size() || l.source >= tree.size() || !tree[l.receiver].isLeaf())
        throw Error(FileLoc{path},
                    "inconsistent solution file: a cluster link refers to a "
                    "missing node");
  }
  s.clusterLinks_ = c.clusterLinks;
  s.buildClusterIndex();
  s.B_ = c.B, s.H_ = c.H, s.Hleaf_ = c.Hleaf;
  s.FleafSum_ = c.FleafSum, s.spread_ = c.spread, s.enclosed_ = c.enclosed;
  s.raysClosed_.assign(c.enclosed.size(), -1);  // re-tested if the solution is refined further
  s.emission_ = c.emission, s.reflectance_ = c.reflectance;
  s.emittedLuminance_ = c.emittedLuminance, s.minArea_ = c.minArea;
  s.energy_ = c.energy;
  s.stats_ = c.stats;
  return solver;
}

void SolutionFile::makeConsistent(Solver &s) {
  s.gatherPushPull();
  s.computeEnergy();
}

namespace {
std::string readWholeFile(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(FileLoc{path}, "cannot open solution file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(FileLoc{path}, "cannot read solution file");
  return ss.str();
}
}  // namespace

void saveSolution(const Solver &solver, const std::string &path) {
  std::string bytes = SolutionFile::encode(solver);
  writeFileAtomically(
      path, [&](std::ostream &out) { out.write(bytes.data(), std::streamsize(bytes.size())); },
      true);
}

std::unique_ptr<Solver> loadSolution(const std::string &path, const Scene &scene,
                                     std::atomic<bool> *cancel) {
  auto contents = SolutionFile::decode(readWholeFile(path), path);
  return SolutionFile::restore(*contents, scene, cancel, path);
}

LoadedSolution loadSolution(const std::string &path, const std::string &scenePath,
                            std::atomic<bool> *cancel) {
  auto contents = SolutionFile::decode(readWholeFile(path), path);
  LoadedSolution out;
  out.scenePath = SolutionFile::scenePath(*contents);
  std::string sp = scenePath.empty() ? out.scenePath : scenePath;
  if (sp.empty()) throw Error(FileLoc{path}, "the solution names no scene file: give the scene");
  try {
    out.scene = std::make_unique<Scene>(loadScene(sp));
  } catch (const Error &e) {
    throw Error(FileLoc{path},
                "cannot load the scene the solution was saved for: " + std::string(e.what()));
  }
  out.solver = SolutionFile::restore(*contents, *out.scene, cancel, path);
  return out;
}

std::string solutionScenePath(const std::string &path) {
  return SolutionFile::scenePath(*SolutionFile::decode(readWholeFile(path), path));
}

void makeConsistent(Solver &solver) {
  SolutionFile::makeConsistent(solver);
}

}  // namespace hrad
