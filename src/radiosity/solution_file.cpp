#include "radiosity/solution_file.h"

#include "core/atomic_file.h"
#include "core/error.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string_view>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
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

// The archives a section's field list is visited with: Writer encodes (little-endian), Reader
// decodes with bounds checks, Counter adds up the bytes of a record's fixed fields (the least a
// record takes, which bounds the counts a reader accepts). Each takes fields with operator() and
// sequences with sequence(vector, minimum record bytes, visit one item); version() is the
// format version being written or read.
class Writer {
 public:
  explicit Writer(uint32_t version = SolutionFile::kVersion) : version_(version) {}
  uint32_t version() const { return version_; }
  static constexpr bool kReading = false;
  template <class... T>
  void operator()(const T &...v) {
    (put(v), ...);
  }
  template <class T, class Visit>
  void sequence(const std::vector<T> &items, size_t, Visit &&visit) {
    put(uint64_t(items.size()));
    for (const T &item : items) visit(item);
  }
  // The count of the items that follow
  void count(uint64_t n, size_t) { put(n); }
  void bytes(const std::string &s) { buf_ += s; }
  std::string &data() { return buf_; }

 private:
  void put(uint8_t v) { buf_.push_back(char(v)); }
  void put(bool v) { put(uint8_t(v)); }
  void put(int8_t v) { put(uint8_t(v)); }
  void put(uint32_t v) {
    for (int i = 0; i < 4; ++i) buf_.push_back(char((v >> (8 * i)) & 0xff));
  }
  void put(uint64_t v) {
    for (int i = 0; i < 8; ++i) buf_.push_back(char((v >> (8 * i)) & 0xff));
  }
  void put(int32_t v) { put(uint32_t(v)); }
  void put(float v) { put(std::bit_cast<uint32_t>(v)); }
  void put(double v) { put(std::bit_cast<uint64_t>(v)); }
  void put(const Vec2 &v) { put(v.x), put(v.y); }
  void put(const Vec3 &v) { put(v.x), put(v.y), put(v.z); }
  void put(const std::string &s) {
    put(uint32_t(s.size()));
    buf_ += s;
  }
  template <class E>
  requires std::is_enum_v<E>
  void put(E e) { put(static_cast<std::underlying_type_t<E>>(e)); }
  uint32_t version_;
  std::string buf_;
};

class Reader {
 public:
  Reader(const char *data, size_t n, const std::string &path, const char *section,
         uint32_t version = SolutionFile::kVersion)
      : p_(data), n_(n), path_(path), section_(section), version_(version) {}
  uint32_t version() const { return version_; }
  static constexpr bool kReading = true;
  template <class... T>
  void operator()(T &...v) {
    (get(v), ...);
  }
  template <class T, class Visit>
  void sequence(std::vector<T> &items, size_t itemBytes, Visit &&visit) {
    uint64_t n = 0;
    count(n, itemBytes);
    items.resize(size_t(n));
    for (T &item : items) visit(item);
  }
  // A count of items of at least `itemBytes` each that must fit in the rest of the payload
  void count(uint64_t &n, size_t itemBytes) {
    get(n);
    if (itemBytes > 0 && n > (n_ - pos_) / itemBytes)
      fail("count " + std::to_string(n) + " too large");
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
  void get(uint8_t &v) { v = uint8_t(*take(1)); }
  void get(bool &v) { v = uint8_t(*take(1)) != 0; }
  void get(int8_t &v) { v = int8_t(*take(1)); }
  void get(uint32_t &v) {
    const char *s = take(4);
    v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(s[i])) << (8 * i);
  }
  void get(uint64_t &v) {
    const char *s = take(8);
    v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t(uint8_t(s[i])) << (8 * i);
  }
  void get(int32_t &v) {
    uint32_t u = 0;
    get(u);
    v = int32_t(u);
  }
  void get(float &v) {
    uint32_t u = 0;
    get(u);
    v = std::bit_cast<float>(u);
  }
  void get(double &v) {
    uint64_t u = 0;
    get(u);
    v = std::bit_cast<double>(u);
  }
  void get(Vec2 &v) { get(v.x), get(v.y); }
  void get(Vec3 &v) { get(v.x), get(v.y), get(v.z); }
  void get(std::string &s) {
    uint32_t n = 0;
    get(n);
    s.assign(take(n), n);
  }
  template <class E>
  requires std::is_enum_v<E>
  void get(E &e) {
    std::underlying_type_t<E> u{};
    get(u);
    e = E(u);
  }
  const char *p_;
  size_t n_, pos_ = 0;
  std::string path_;
  const char *section_;
  uint32_t version_;
};

class Counter {
 public:
  static constexpr bool kReading = false;
  uint32_t version() const { return SolutionFile::kVersion; }
  template <class... T>
  void operator()(const T &...v) {
    ((bytes += size(v)), ...);
  }
  template <class T, class Visit>
  void sequence(const std::vector<T> &, size_t, Visit &&) {
    bytes += 8;
  }
  void count(uint64_t, size_t) { bytes += 8; }
  size_t bytes = 0;

 private:
  template <class T>
  static size_t size(const T &) {
    if constexpr (std::is_same_v<T, Vec2>) return 16;
    if constexpr (std::is_same_v<T, Vec3>) return 24;
    if constexpr (std::is_same_v<T, std::string>) return 4;
    if constexpr (std::is_same_v<T, bool>) return 1;
    if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) return sizeof(T);
  }
};

// The bytes of a record's fixed fields, as its field list writes them
template <class T, class Visit>
size_t recordBytes(Visit &&visit) {
  Counter c;
  T item{};
  visit(c, item);
  return c.bytes;
}

using SolutionHeader = SolutionFile::Header;

// The field lists, one per section, each serving Writer, Reader and Counter alike. O is
// SolverOptions, S SolverState and so on, const when writing.
template <class Ar, class O>
void optionFields(Ar &ar, O &o) {
  ar(o.eps, o.minArea, o.oracle, o.visibilitySamples, o.tolerance, o.normalizeEnclosed,
     o.maxRefinePasses, o.maxIterations);
  // Version 5: every option that changes the links (clusters are in LINK since version 3)
  if (ar.version() >= 5) ar(o.inheritVisibility, o.shaftCulling, o.listedRays);
}

template <class Ar, class V>
void viewFields(Ar &ar, V &v) {
  ar(v.name, v.eye, v.target, v.up, v.vfovDeg, v.width, v.height);
}

template <class Ar, class Header, class O, class S>
void metaFields(Ar &ar, Header &h, O &o, S &s) {
  ar(h.scenePath, h.sceneHash, h.patchCount, h.materialCount);
  optionFields(ar, o);
  ar(s.emittedLuminance, s.minArea);
  // Version 9: the part of it from luminaires, sun and sky
  if (ar.version() >= 9) ar(s.directLuminance);
  auto &st = s.stats;
  ar(st.secondsLinking, st.secondsSolving, st.secondsTotal, st.rays, st.linkEstimates,
     st.refinePasses, st.iterations, st.converged, st.cancelled);
  ar(s.energy.emitted, s.energy.absorbed, s.energy.escaped, s.energy.unconverged);
  // Version 7: the views refinement was weighed for (none: view-independent)
  if (ar.version() >= 7)
    ar.sequence(s.views, recordBytes<Camera>([](auto &c, auto &v) { viewFields(c, v); }),
                [&](auto &v) { viewFields(ar, v); });
}

template <class Ar, class E>
void elementFields(Ar &ar, E &e) {
  ar(e.cell.lo, e.cell.hi, e.centroid, e.area, e.patch, e.parent, e.firstChild, e.region,
     e.childCount, e.depth, e.reason);
}

template <class Ar, class R>
void regionFields(Ar &ar, R &r) {
  ar.sequence(r.rings, 8, [&](auto &ring) { ar.sequence(ring, 16, [&](auto &q) { ar(q); }); });
  ar.sequence(r.triangles, 48, [&](auto &t) { ar(t[0], t[1], t[2]); });
  ar(r.area);
}

template <class Ar, class L>
void linkFields(Ar &ar, L &l) {
  ar(l.receiver, l.source, l.F, l.kernelSpread, l.visibilitySpread, l.slopeX, l.slopeY,
     l.sourceSlopeX, l.sourceSlopeY);
}

template <class Ar, class L>
void clusterLinkFields(Ar &ar, L &l) {
  ar(l.receiver, l.source, l.visibility, l.geometricVisibility, l.scale);
}

template <class Ar, class Header, class O, class S>
void linkSection(Ar &ar, Header &h, O &o, S &s) {
  ar.sequence(s.links, recordBytes<Link>([](auto &c, auto &l) { linkFields(c, l); }),
              [&](auto &l) { linkFields(ar, l); });
  ar.sequence(s.linkOffset, 4, [&](auto &v) { ar(v); });
  // Version 3: the cluster links (the tree is rebuilt from the scene; its size is checked)
  if (ar.version() < 3) return;
  ar(o.clusters, h.clusterNodes);
  // Version 6: cluster links may land on groups of patches
  if (ar.version() >= 6) ar(o.clusterGroups);
  ar.sequence(s.clusterLinks,
              recordBytes<ClusterLink>([](auto &c, auto &l) { clusterLinkFields(c, l); }),
              [&](auto &l) { clusterLinkFields(ar, l); });
}

template <class Ar, class S>
void radiosityFields(Ar &ar, S &s) {
  // Per element
  uint64_t n = s.B.size();
  ar.count(n, 3 * 24 + 2 * 8 + 1);
  if constexpr (Ar::kReading) {
    s.B.resize(n), s.H.resize(n), s.Hleaf.resize(n);
    s.FleafSum.resize(n), s.spread.resize(n), s.enclosed.resize(n);
  }
  for (size_t id = 0; id < n; ++id)
    ar(s.B[id], s.H[id], s.Hleaf[id], s.FleafSum[id], s.spread[id], s.enclosed[id]);
  // Per patch
  uint64_t np = s.emission.size();
  ar.count(np, 2 * 24);
  if constexpr (Ar::kReading) s.emission.resize(np), s.reflectance.resize(np);
  for (size_t p = 0; p < np; ++p) ar(s.emission[p], s.reflectance[p]);
  // Version 9: the direct light of luminaires, sun and sky per element, and the points it was
  // estimated from (a scene with such lights)
  bool direct = false;
  if constexpr (!Ar::kReading)
    direct = std::any_of(s.directPointCount.begin(), s.directPointCount.end(),
                         [](uint16_t k) { return k != 0; });
  if (ar.version() >= 9) {
    ar(direct);
    if (direct) {
      if constexpr (Ar::kReading)
        s.Hdirect.resize(n), s.HdirectDaylight.resize(n), s.directPointCount.resize(n),
            s.directDone.resize(n);
      for (size_t id = 0; id < n; ++id) {
        uint32_t points = 0;
        if constexpr (!Ar::kReading) points = s.directPointCount[id];
        ar(s.Hdirect[id], s.HdirectDaylight[id], points, s.directDone[id]);
        if constexpr (Ar::kReading) {
          if (points > 0xffff) ar.fail("an element's direct light has too many points");
          s.directPointCount[id] = uint16_t(points);
        }
      }
    }
  }
  // Version 8: the light groups' solutions (light_groups.h), each with its name, its per-patch
  // emission, its per-element B, H and Hleaf and its energy report; version 9: its luminaires,
  // sun and sky, their power and (a scene with such lights) its per-element direct light
  if (ar.version() < 8) return;
  uint64_t groups = s.groups.size();
  ar.count(groups, 5 + np * 24 + n * 3 * 24 + 5 * 24);
  if constexpr (Ar::kReading) s.groups.resize(groups);
  for (auto &g : s.groups) {
    ar(g.name, g.material);
    if constexpr (Ar::kReading)
      g.emission.resize(np), g.B.resize(n), g.H.resize(n), g.Hleaf.resize(n);
    for (size_t p = 0; p < np; ++p) ar(g.emission[p]);
    for (size_t id = 0; id < n; ++id) ar(g.B[id], g.H[id], g.Hleaf[id]);
    ar(g.energy.emitted, g.energy.absorbed, g.energy.escaped, g.energy.unconverged, g.weight);
    if (ar.version() < 9) continue;
    ar.sequence(g.luminaires, 4, [&](auto &l) { ar(l); });
    ar(g.sun, g.sky, g.directPower);
    if (!direct) continue;
    if constexpr (Ar::kReading) g.Hdirect.resize(n), g.HdirectDaylight.resize(n);
    for (size_t id = 0; id < n; ++id) ar(g.Hdirect[id], g.HdirectDaylight[id]);
  }
}

template <class Ar, class V>
void elementSection(Ar &ar, V &elements) {
  ar.sequence(elements, recordBytes<Element>([](auto &c, auto &e) { elementFields(c, e); }),
              [&](auto &e) { elementFields(ar, e); });
}

template <class Ar, class V>
void regionSection(Ar &ar, V &regions) {
  ar.sequence(regions, recordBytes<mesh::Region>([](auto &c, auto &r) { regionFields(c, r); }),
              [&](auto &r) { regionFields(ar, r); });
}

// The sections of a file, each framed with its size and checksum, after the file's header
std::string encodeFields(const SolutionHeader &header, const SolverOptions &o,
                         const std::vector<Element> &elements,
                         const std::vector<mesh::Region> &regions, const SolverState &s,
                         uint32_t version) {
  HRAD_CHECK(version >= SolutionFile::kOldestVersion && version <= SolutionFile::kVersion);
  if (version < 3 && !s.clusterLinks.empty())
    throw Error("solution file format version " + std::to_string(version) +
                " cannot hold cluster links");
  const bool direct = std::any_of(s.directPointCount.begin(), s.directPointCount.end(),
                                  [](uint16_t k) { return k != 0; });
  if (direct)
    HRAD_CHECK(s.Hdirect.size() == s.B.size() && s.HdirectDaylight.size() == s.B.size() &&
               s.directPointCount.size() == s.B.size() && s.directDone.size() == s.B.size());
  for (const GroupSolution &g : s.groups)
    HRAD_CHECK(
        g.emission.size() == s.emission.size() && g.B.size() == s.B.size() &&
        g.H.size() == s.B.size() && g.Hleaf.size() == s.B.size() &&
        (!direct || (g.Hdirect.size() == s.B.size() && g.HdirectDaylight.size() == s.B.size())));
  std::vector<Writer> sec(kSectionCount, Writer(version));
  metaFields(sec[0], header, o, s);
  elementSection(sec[1], elements);
  regionSection(sec[2], regions);
  linkSection(sec[3], header, o, s);
  radiosityFields(sec[4], s);

  Writer out;
  out.bytes(std::string(kMagic, 8));
  out(version, uint32_t(0), kSectionCount, uint32_t(0));
  for (uint32_t k = 0; k < kSectionCount; ++k) {
    const std::string &payload = sec[k].data();
    out.bytes(std::string(kSections[k], 4));
    out(uint32_t(0), uint64_t(payload.size()), fnv1a(payload.data(), payload.size()));
    out.bytes(payload);
  }
  return std::move(out.data());
}

}  // namespace

uint64_t scenePatchHash(const Scene &scene) {
  Writer w;
  w(uint64_t(scene.patches.size()));
  for (const Patch &p : scene.patches) {
    w(p.material, p.reversed, uint32_t(p.vertices.size()));
    for (const Vec3 &v : p.vertices) w(v);
  }
  w(uint64_t(scene.materials.size()));
  for (const Material &m : scene.materials) w(m.name, m.reflectance, m.twoSided);
  return fnv1a(w.data().data(), w.data().size());
}

std::string SolutionFile::encode(const Solver &solver, uint32_t version) {
  const Hierarchy &h = solver.hierarchy();
  const Scene &scene = solver.scene();
  SolutionHeader header;
  header.scenePath = scene.path.empty()
                         ? std::string()
                         : std::filesystem::absolute(scene.path).lexically_normal().string();
  header.sceneHash = scenePatchHash(scene);
  header.patchCount = uint32_t(scene.patches.size());
  header.materialCount = uint32_t(scene.materials.size());
  header.clusterNodes = uint32_t(solver.clusters().size());
  return encodeFields(header, solver.options(), h.elements(), h.regions(), solver.state(), version);
}

std::string SolutionFile::encode(const Contents &c, uint32_t version) {
  const SolverState &s = c.state;
  const size_t n = s.B.size();
  HRAD_CHECK(s.H.size() == n && s.Hleaf.size() == n && s.FleafSum.size() == n &&
             s.spread.size() == n && s.enclosed.size() == n &&
             s.emission.size() == s.reflectance.size());
  return encodeFields(c.header, c.options, c.elements, c.regions, s, version);
}
namespace {
bool finite(const Vec2 &v) {
  return std::isfinite(v.x) && std::isfinite(v.y);
}
bool finite(const Vec3 &v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

// The framing of the sections: their payloads, each checked against its checksum
struct Sections {
  uint32_t version = 0;
  const char *payload[kSectionCount];
  size_t size[kSectionCount];
};

Sections frame(std::string_view bytes, const std::string &path) {
  auto fail = [&](const std::string &what) { throw Error(FileLoc{path}, what); };
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    fail("not an hrad solution file (no HRADSOL magic at the start)");
  if (bytes.size() < kHeaderBytes)
    fail("truncated solution file: " + std::to_string(bytes.size()) +
         " bytes, shorter than the 24-byte header");
  Reader header(bytes.data() + 8, kHeaderBytes - 8, path, "header");
  Sections out;
  uint32_t flags = 0, count = 0, reserved = 0;
  header(out.version, flags, count, reserved);
  const uint32_t version = out.version;
  if (version > SolutionFile::kVersion)
    fail("solution file format version " + std::to_string(version) +
         " is newer than this hrad reads (up to " + std::to_string(SolutionFile::kVersion) +
         "): update hrad");
  if (version == 0) fail("corrupt solution file: format version 0");
  // Version 1 links carried no slopes: its radiosities belong to another transfer operator.
  // Version 2 had no cluster links (its solutions linked every pair of patches).
  if (version < SolutionFile::kOldestVersion)
    fail("solution file format version " + std::to_string(version) +
         " was written by an older hrad (its links lack the transfer slopes): solve the scene "
         "again");
  if (flags != 0 || reserved != 0) fail("corrupt solution file header (reserved fields not zero)");
  if (count != kSectionCount)
    fail("corrupt solution file header: " + std::to_string(count) + " sections, expected " +
         std::to_string(kSectionCount));
  size_t pos = kHeaderBytes;
  for (uint32_t k = 0; k < kSectionCount; ++k) {
    const std::string name = kSections[k];
    if (bytes.size() - pos < kSectionHeaderBytes)
      fail("truncated solution file: it ends in the header of section " + name + " (" +
           std::to_string(bytes.size()) + " bytes)");
    if (std::memcmp(bytes.data() + pos, name.data(), 4) != 0)
      fail("corrupt solution file: expected section " + name + " at byte " + std::to_string(pos));
    Reader sh(bytes.data() + pos + 4, kSectionHeaderBytes - 4, path, name.c_str());
    uint32_t zero = 0;
    uint64_t size = 0, sum = 0;
    sh(zero, size, sum);
    if (zero != 0) fail("corrupt solution file: reserved field of section " + name + " not zero");
    pos += kSectionHeaderBytes;
    if (size > bytes.size() - pos)
      fail("truncated solution file: section " + name + " needs " + std::to_string(size) +
           " bytes at byte " + std::to_string(pos) + ", the file has " +
           std::to_string(bytes.size()));
    if (fnv1a(bytes.data() + pos, size_t(size)) != sum)
      fail("corrupt solution file: checksum mismatch in section " + name);
    out.payload[k] = bytes.data() + pos;
    out.size[k] = size_t(size);
    pos += size_t(size);
  }
  if (pos != bytes.size())
    fail("corrupt solution file: " + std::to_string(bytes.size() - pos) +
         " unexpected bytes after the last section");
  return out;
}

// Values each section must hold, whatever its checksum says (a file can be edited and its
// checksums recomputed): finite numbers in their ranges.
void checkValues(Reader &r, const SolutionFile::Contents &c) {
  const SolverOptions &o = c.options;
  if (uint32_t(o.oracle) > uint32_t(OracleKind::BFA))
    r.fail("unknown oracle " + std::to_string(uint32_t(o.oracle)));
  if (!(o.eps > 0.0 && std::isfinite(o.eps)) || !(o.minArea > 0.0 && o.minArea < 1.0) ||
      o.visibilitySamples < 1 || o.visibilitySamples > 256 ||
      !(o.tolerance > 0.0 && std::isfinite(o.tolerance)) || o.maxRefinePasses < 1 ||
      o.maxIterations < 1)
    r.fail("an option is out of its range");
  const SolverState &s = c.state;
  if (!(s.emittedLuminance >= 0.0 && std::isfinite(s.emittedLuminance)) ||
      !(s.minArea > 0.0 && std::isfinite(s.minArea)))
    r.fail("the emitted power or the smallest element area is not a finite positive number");
  const EnergyBalance &e = s.energy;
  if (!finite(e.emitted) || !finite(e.absorbed) || !finite(e.escaped) || !finite(e.unconverged))
    r.fail("an energy is not finite");
  for (const Camera &v : s.views)
    if (!finite(v.eye) || !finite(v.target) || !finite(v.up) || v.eye == v.target ||
        !(v.vfovDeg > 0.0 && v.vfovDeg < 180.0) || v.width < 1 || v.height < 1)
      r.fail("view '" + v.name + "' is not a camera (eye, target, up, field of view or size)");
}

void checkElements(Reader &r, const SolutionFile::Contents &c) {
  for (const Element &e : c.elements) {
    if (uint8_t(e.reason) > uint8_t(RefineReason::MinArea)) r.fail("unknown refinement reason");
    if (!finite(e.cell.lo) || !finite(e.cell.hi) || !(e.cell.lo.x <= e.cell.hi.x) ||
        !(e.cell.lo.y <= e.cell.hi.y) || !finite(e.centroid))
      r.fail("an element's cell or centroid is not finite");
    if (e.childCount > 4) r.fail("an element has more than four children");
  }
}

void checkRegions(Reader &r, const SolutionFile::Contents &c) {
  for (const mesh::Region &g : c.regions) {
    if (g.rings.empty() || g.triangles.empty() || !(g.area > 0.0) || !std::isfinite(g.area))
      r.fail("a clipped region is empty");
    for (const mesh::Ring &ring : g.rings)
      if (!mesh::isSimple(ring)) r.fail("a clipped region's ring is not a simple polygon");
    for (const mesh::Triangle2 &t : g.triangles)
      if (!finite(t[0]) || !finite(t[1]) || !finite(t[2]))
        r.fail("a clipped region's triangle is not finite");
  }
}

void checkLinks(Reader &r, const SolutionFile::Contents &c) {
  for (const Link &l : c.state.links)
    if (!(l.F >= 0.0f) || !std::isfinite(l.F) || !std::isfinite(l.kernelSpread) ||
        !std::isfinite(l.visibilitySpread) || !std::isfinite(l.slopeX) ||
        !std::isfinite(l.slopeY) || !std::isfinite(l.sourceSlopeX) ||
        !std::isfinite(l.sourceSlopeY))
      r.fail("a link's form factor or slopes are not finite");
  for (const ClusterLink &l : c.state.clusterLinks) {
    if (!(l.visibility >= 0.0f && l.visibility <= 1.0f && l.geometricVisibility >= 0.0f &&
          l.geometricVisibility <= 1.0f))
      r.fail("a cluster link's visibility is not in [0, 1]");
    if (!(l.scale >= 0.0f && std::isfinite(l.scale)))
      r.fail("a cluster link's kernel scale is not a finite non-negative number");
  }
}

void checkRadiosity(Reader &r, const SolutionFile::Contents &c) {
  const SolverState &s = c.state;
  for (size_t id = 0; id < s.B.size(); ++id)
    if (!finite(s.B[id]) || !finite(s.H[id]) || !finite(s.Hleaf[id]) ||
        !std::isfinite(s.FleafSum[id]) || !std::isfinite(s.spread[id]) ||
        (s.enclosed[id] != 0 && s.enclosed[id] != 1))
      r.fail("element " + std::to_string(id) + " has a radiosity that is not finite");
  for (size_t id = 0; id < s.Hdirect.size(); ++id)
    if (!finite(s.Hdirect[id]) || !finite(s.HdirectDaylight[id]) || s.directDone[id] > 2)
      r.fail("element " + std::to_string(id) + " has a direct irradiance that is not finite");
  if (!std::isfinite(s.directLuminance) || s.directLuminance < 0.0)
    r.fail("the direct light's luminance is not a finite number >= 0");
  for (size_t p = 0; p < s.emission.size(); ++p)
    if (!finite(s.emission[p]) || !finite(s.reflectance[p]) ||
        glm::any(glm::lessThan(s.emission[p], RGB(0.0))) ||
        glm::any(glm::lessThan(s.reflectance[p], RGB(0.0))) ||
        glm::any(glm::greaterThan(s.reflectance[p], RGB(1.0))))
      r.fail("patch " + std::to_string(p) + " has an emission or reflectance out of range");
  for (size_t g = 0; g < s.groups.size(); ++g) {
    const GroupSolution &gs = s.groups[g];
    const std::string which = "light group " + std::to_string(g);
    if (gs.name.empty()) r.fail(which + " has no name");
    for (size_t k = 0; k < g; ++k)
      if (s.groups[k].name == gs.name) r.fail(which + " repeats the name '" + gs.name + "'");
    for (const RGB &E : gs.emission)
      if (!finite(E) || glm::any(glm::lessThan(E, RGB(0.0))))
        r.fail(which + " has an emission out of range");
    for (size_t id = 0; id < gs.B.size(); ++id)
      if (!finite(gs.B[id]) || !finite(gs.H[id]) || !finite(gs.Hleaf[id]))
        r.fail(which + " has a radiosity that is not finite");
    for (size_t id = 0; id < gs.Hdirect.size(); ++id)
      if (!finite(gs.Hdirect[id]) || !finite(gs.HdirectDaylight[id]))
        r.fail(which + " has a direct irradiance that is not finite");
    if (!finite(gs.directPower) || glm::any(glm::lessThan(gs.directPower, RGB(0.0))))
      r.fail(which + " has a direct power out of range");
    for (size_t k = 0; k < gs.luminaires.size(); ++k)
      for (size_t j = 0; j < k; ++j)
        if (gs.luminaires[j] == gs.luminaires[k]) r.fail(which + " repeats a luminaire");
    const EnergyBalance &e = gs.energy;
    if (!finite(e.emitted) || !finite(e.absorbed) || !finite(e.escaped) || !finite(e.unconverged))
      r.fail(which + " has an energy that is not finite");
    if (!finite(gs.weight) || glm::any(glm::lessThan(gs.weight, RGB(0.0))))
      r.fail(which + " has a weight that is not a finite number >= 0");
  }
}

// The hierarchy and the links as a whole: ids in range, parents and children that agree, every
// region used by one element, areas that add up, link indices that match the links, arrays of
// matching sizes.
void checkStructure(const SolutionFile::Contents &c, const std::string &path) {
  auto bad = [&](const std::string &what) {
    throw Error(FileLoc{path}, "inconsistent solution file: " + what);
  };
  const size_t n = c.elements.size(), P = c.header.patchCount;
  if (n < P) bad("fewer elements than patches");
  std::vector<uint8_t> regionUsed(c.regions.size(), 0);
  for (uint32_t id = 0; id < n; ++id) {
    const Element &e = c.elements[id];
    const std::string which = "element " + std::to_string(id);
    bool root = id < P;
    if (e.patch >= P || (root && (e.patch != id || e.parent != kInvalidId || e.depth != 0)) ||
        (!root && (e.parent >= id || c.elements[e.parent].patch != e.patch)))
      bad(which + " has a bad patch or parent");
    if (!root) {
      const Element &p = c.elements[e.parent];
      if (p.childCount == 0 || id < p.firstChild || id >= p.firstChild + p.childCount ||
          e.depth != p.depth + 1)
        bad(which + " is not among its parent's children");
      // Within the parent's, so every cell lies in its patch's (a root's cell is checked
      // against the scene): point location descends through them
      if (!(e.cell.lo.x >= p.cell.lo.x && e.cell.lo.y >= p.cell.lo.y &&
            e.cell.hi.x <= p.cell.hi.x && e.cell.hi.y <= p.cell.hi.y))
        bad(which + "'s cell is not inside its parent's cell");
    }
    if (e.childCount > 0) {
      if (e.firstChild <= id || e.firstChild >= n || size_t(e.firstChild) + e.childCount > n)
        bad(which + " has bad children");
      double area = 0.0;
      for (uint32_t k = e.firstChild; k < e.firstChild + e.childCount; ++k) {
        if (c.elements[k].parent != id) bad(which + " has children of another parent");
        area += c.elements[k].area;
      }
      if (!(std::abs(area - e.area) <= 1e-6 * e.area))
        bad(which + "'s children's areas do not add up to its own");
    }
    if (e.region != kInvalidId) {
      if (e.region >= c.regions.size()) bad(which + " has a bad region");
      if (regionUsed[e.region]++) bad(which + " shares its region with another element");
    }
    if (!(e.area > 0.0) || !std::isfinite(e.area)) bad(which + " has a bad area");
  }
  const SolverState &s = c.state;
  for (const Link &l : s.links)
    if (l.receiver >= n || l.source >= n) bad("a link refers to a missing element");
  if (s.linkOffset.size() != n + 1 || s.linkOffset[0] != 0 || s.linkOffset[n] != s.links.size())
    bad("link index does not match the links");
  for (uint32_t id = 0; id < n; ++id) {
    if (s.linkOffset[id] > s.linkOffset[id + 1]) bad("link index is not sorted");
    for (uint32_t k = s.linkOffset[id]; k < s.linkOffset[id + 1]; ++k)
      if (s.links[k].receiver != id) bad("link index does not match the links");
  }
  if (s.B.size() != n) bad("radiosity arrays do not match the elements");
  if (s.emission.size() != P) bad("per-patch arrays do not match the patches");
}

// Finite is not enough: rendering and relighting sum and average these values over many
// elements (the smooth render's vertex averages sum area x value), and values near the largest
// double overflow there. Every radiosity, irradiance and emission must be at most kMaxValue W/m^2,
// far above any light (sunlight gives 1e3 W/m^2, the sun's surface emits 6e7 W/m^2), and the power
// they carry (area x value, summed over the elements) at most kMaxValue W.
void checkMagnitudes(const SolutionFile::Contents &c, const std::string &path) {
  constexpr double kMaxValue = 1e300;
  const SolverState &s = c.state;
  auto num = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return std::string(buf);
  };
  auto bad = [&](const std::string &what) {
    throw Error(FileLoc{path}, "implausible solution file: " + what + " beyond " + num(kMaxValue));
  };
  auto largest = [](const RGB &v) {
    return std::max({std::abs(v.r), std::abs(v.g), std::abs(v.b)});
  };
  double B = 0.0, H = 0.0, Hleaf = 0.0;  // sum of area x |value|
  for (size_t id = 0; id < c.elements.size(); ++id) {
    const double m = std::max({largest(s.B[id]), largest(s.H[id]), largest(s.Hleaf[id])});
    if (!(m <= kMaxValue))
      bad("element " + std::to_string(id) + " has a radiosity or irradiance of " + num(m) +
          " W/m^2,");
    const double a = c.elements[id].area;
    B += a * largest(s.B[id]), H += a * largest(s.H[id]), Hleaf += a * largest(s.Hleaf[id]);
  }
  double E = 0.0;
  for (size_t p = 0; p < s.emission.size(); ++p) {
    if (!(largest(s.emission[p]) <= kMaxValue))
      bad("patch " + std::to_string(p) + " has an emitted radiosity of " +
          num(largest(s.emission[p])) + " W/m^2,");
    E += c.elements[p].area * largest(s.emission[p]);
  }
  if (!(std::max({B, H, Hleaf, E}) <= kMaxValue))
    bad("the power the elements' radiosities or irradiances carry (area x value, summed) is " +
        num(std::max({B, H, Hleaf, E})) + " W,");
  // Each light group as the solution (relighting sums them with weights)
  for (size_t g = 0; g < s.groups.size(); ++g) {
    const GroupSolution &gs = s.groups[g];
    double sum = 0.0, most = 0.0;
    for (size_t id = 0; id < c.elements.size(); ++id) {
      const double m = std::max({largest(gs.B[id]), largest(gs.H[id]), largest(gs.Hleaf[id])});
      most = std::max(most, m);
      sum += c.elements[id].area * m;
    }
    for (size_t p = 0; p < gs.emission.size(); ++p) {
      most = std::max(most, largest(gs.emission[p]));
      sum += c.elements[p].area * largest(gs.emission[p]);
    }
    if (!(most <= kMaxValue && sum <= kMaxValue))
      bad("light group " + std::to_string(g) + " has a radiosity, irradiance or power");
  }
}
}  // namespace

std::unique_ptr<SolutionFile::Contents> SolutionFile::decode(std::string_view bytes,
                                                             const std::string &path) {
  const Sections sec = frame(bytes, path);
  const uint32_t version = sec.version;
  auto c = std::make_unique<Contents>();
  // Payloads, each read to its exact end and its values checked
  auto section = [&](uint32_t k, auto &&read, auto &&check) {
    Reader r(sec.payload[k], sec.size[k], path, kSections[k], version);
    read(r);
    r.end();
    check(r, *c);
  };
  section(
      0, [&](Reader &r) { metaFields(r, c->header, c->options, c->state); }, checkValues);
  section(
      1, [&](Reader &r) { elementSection(r, c->elements); }, checkElements);
  section(
      2, [&](Reader &r) { regionSection(r, c->regions); }, checkRegions);
  c->options.clusters = false;  // (version 2)
  section(
      3, [&](Reader &r) { linkSection(r, c->header, c->options, c->state); }, checkLinks);
  // Version 3 cluster links scaled the far field taken at their pieces' centers: with this
  // hrad's first-order pieces their form factors would not sum to the closed form
  if (version == 3 && !c->state.clusterLinks.empty())
    throw Error(FileLoc{path},
                "solution file format version 3 was written by an older hrad whose cluster links "
                "take another far field: solve the scene again");
  section(
      4, [&](Reader &r) { radiosityFields(r, c->state); }, checkRadiosity);
  checkStructure(*c, path);
  checkMagnitudes(*c, path);
  return c;
}

std::string SolutionFile::scenePath(const Contents &c) {
  return c.header.scenePath;
}

std::unique_ptr<Solver> SolutionFile::restore(Contents &&c, const Scene &scene,
                                              std::atomic<bool> *cancel, const std::string &path) {
  uint64_t hash = scenePatchHash(scene);
  if (scene.patches.size() != c.header.patchCount || hash != c.header.sceneHash) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%016llx, saved for %016llx", (unsigned long long)hash,
                  (unsigned long long)c.header.sceneHash);
    throw Error(FileLoc{path},
                "the scene '" + scene.path + "' has changed since the solution was saved (" +
                    std::to_string(scene.patches.size()) + " patches hashing to " + buf + ", " +
                    std::to_string(c.header.patchCount) + " patches): solve it again");
  }
  // The elements must be the cells of the scene's patches: a root's cell is its patch's box, its
  // area the patch's
  Hierarchy fresh(scene);
  for (uint32_t p = 0; p < scene.patches.size(); ++p)
    if (c.elements[p].cell.lo != fresh[p].cell.lo || c.elements[p].cell.hi != fresh[p].cell.hi ||
        c.elements[p].area != fresh[p].area)
      throw Error(FileLoc{path}, "inconsistent solution file: the root element of patch " +
                                     std::to_string(p) + " is not the patch's cell and area");
  if (!c.state.clusterLinks.empty()) {
    const ClusterTree tree(scene, fresh);
    if (c.header.clusterNodes != tree.size())
      throw Error(FileLoc{path},
                  "inconsistent solution file: " + std::to_string(c.header.clusterNodes) +
                      " cluster nodes saved, the scene builds " + std::to_string(tree.size()) +
                      " (a solution saved by a build that grouped the patches otherwise, or "
                      "for another scene: solve it again)");
    for (const ClusterLink &l : c.state.clusterLinks) {
      if (l.receiver >= tree.size() || l.source >= tree.spatialSize())
        throw Error(FileLoc{path},
                    "inconsistent solution file: a cluster link refers to a missing node");
      if (!c.options.clusterGroups && !tree[l.receiver].isLeaf())
        throw Error(FileLoc{path},
                    "inconsistent solution file: a cluster link lands on a group of patches in "
                    "a solution made without them");
    }
  }
  // The luminaires, sun and sky the direct light was computed for
  const bool sceneDirect = !scene.luminaires.empty() || scene.daylight.sky || scene.daylight.sun;
  const bool savedDirect =
      std::any_of(c.state.directPointCount.begin(), c.state.directPointCount.end(),
                  [](uint16_t k) { return k != 0; });
  if (sceneDirect && !savedDirect)
    throw Error(FileLoc{path}, "the scene '" + scene.path + "' is lit by its " +
                                   scene.nonPolygonLights() +
                                   ", and the solution holds no light of them (saved before the "
                                   "scene had them): solve it again");
  if (!sceneDirect && savedDirect)
    throw Error(FileLoc{path},
                "the solution holds the light of luminaires, a sun or a sky that "
                "the scene '" +
                    scene.path + "' no longer has: solve it again");
  for (const GroupSolution &g : c.state.groups) {
    bool bad = (g.sun && !scene.daylight.sun) || (g.sky && !scene.hasSkyLight());
    for (uint32_t l : g.luminaires) bad = bad || l >= scene.luminaires.size();
    if (bad)
      throw Error(FileLoc{path}, "light group '" + g.name +
                                     "' holds a luminaire, sun or sky that the scene '" +
                                     scene.path + "' no longer has: solve it again");
  }
  // A solver built on the scene (visibility, root elements, cluster tree), then the saved state
  // over it
  SolverOptions options = c.options;
  options.cancel = cancel;
  return std::make_unique<Solver>(scene, options, std::move(c.elements), std::move(c.regions),
                                  std::move(c.state));
}

void makeConsistent(Solver &solver) {
  solver.gatherPushPull();
  solver.computeEnergy();
}

namespace {
// A solution file's bytes: mapped where it is a regular file (no copy: relighting reads whole
// solutions and little else; files are replaced by renaming, never rewritten in place), read
// in chunks otherwise (a pipe)
class FileBytes {
 public:
  explicit FileBytes(const std::string &path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw Error(FileLoc{path}, "cannot open solution file");
    struct stat st {};
    if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
      size_ = size_t(st.st_size);
      map_ = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
      if (map_ == MAP_FAILED) map_ = nullptr;
    }
    if (!map_) {
      char buf[1 << 16];
      ssize_t n;
      while ((n = ::read(fd, buf, sizeof buf)) > 0) read_.append(buf, size_t(n));
      if (n < 0) {
        ::close(fd);
        throw Error(FileLoc{path}, "cannot read solution file");
      }
    }
    ::close(fd);
  }
  ~FileBytes() {
    if (map_) ::munmap(map_, size_);
  }
  FileBytes(const FileBytes &) = delete;
  FileBytes &operator=(const FileBytes &) = delete;
  std::string_view view() const {
    return map_ ? std::string_view(static_cast<const char *>(map_), size_) : read_;
  }

 private:
  void *map_ = nullptr;
  size_t size_ = 0;
  std::string read_;
};
}  // namespace

void saveSolution(const Solver &solver, const std::string &path) {
  std::string bytes = SolutionFile::encode(solver);
  writeFileAtomically(
      path, [&](std::ostream &out) { out.write(bytes.data(), std::streamsize(bytes.size())); },
      true);
}

std::unique_ptr<Solver> loadSolution(const std::string &path, const Scene &scene,
                                     std::atomic<bool> *cancel) {
  auto contents = SolutionFile::decode(FileBytes(path).view(), path);
  return SolutionFile::restore(std::move(*contents), scene, cancel, path);
}

std::unique_ptr<SolutionFile::Contents> readSolution(const std::string &path) {
  return SolutionFile::decode(FileBytes(path).view(), path);
}

void writeSolution(const SolutionFile::Contents &contents, const std::string &path) {
  std::string bytes = SolutionFile::encode(contents);
  writeFileAtomically(
      path, [&](std::ostream &out) { out.write(bytes.data(), std::streamsize(bytes.size())); },
      true);
}

LoadedSolution loadSolution(const std::string &path, const std::string &scenePath,
                            std::atomic<bool> *cancel) {
  return loadSolution(std::move(*readSolution(path)), path, scenePath, cancel);
}

LoadedSolution loadSolution(SolutionFile::Contents &&contents, const std::string &path,
                            const std::string &scenePath, std::atomic<bool> *cancel) {
  LoadedSolution out;
  out.scenePath = SolutionFile::scenePath(contents);
  std::string sp = scenePath.empty() ? out.scenePath : scenePath;
  if (sp.empty()) throw Error(FileLoc{path}, "the solution names no scene file: give the scene");
  try {
    out.scene = std::make_unique<Scene>(loadScene(sp));
  } catch (const Error &e) {
    throw Error(FileLoc{path},
                "cannot load the scene the solution was saved for: " + std::string(e.what()));
  }
  out.solver = SolutionFile::restore(std::move(contents), *out.scene, cancel, path);
  return out;
}

std::string solutionScenePath(const std::string &path) {
  return SolutionFile::scenePath(*SolutionFile::decode(FileBytes(path).view(), path));
}

}  // namespace hrad
