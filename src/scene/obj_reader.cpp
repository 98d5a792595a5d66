// Wavefront OBJ and MTL reader with exact line numbers (docs/scene-format.md lists the subset).
#include "scene/readers.h"

#include "core/log.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>

namespace hrad::detail {
namespace {

namespace fs = std::filesystem;

// Opens a text file that must be a regular file; throws with `from` (the statement that named
// it) when given, else with the file itself.
void openText(std::ifstream &in, const std::string &path, const char *kind, const FileLoc &from) {
  std::error_code ec;
  fs::file_status st = fs::status(path, ec);
  auto fail = [&](const std::string &why) {
    if (!from.file.empty())
      throw Error(from,
                  std::string("cannot open ") + kind + " file " + inQuotes(path, 200) + ": " + why);
    throw Error(FileLoc{path}, std::string("cannot open ") + kind + " file: " + why);
  };
  if (ec || !fs::exists(st)) fail(systemError(ENOENT));
  if (fs::is_directory(st)) fail("it is a directory");
  if (!fs::is_regular_file(st)) fail("not a regular file");
  in.open(path, std::ios::binary);
  if (!in) fail(systemError(errno ? errno : EACCES));
}

// Splits a text file into statements: physical lines end at LF, CRLF or a lone CR; '#' starts a
// comment; a line whose last non-blank character (before any comment) is a backslash continues
// on the next line. Rejects NUL and other control bytes (binary data) and statements longer than
// kMaxLineBytes, so memory stays bounded whatever the input.
class LineReader {
 public:
  // With a loader, polls its cancellation flag and shows the bytes read in a progress display
  // every 64 KiB.
  LineReader(const std::string &path, const char *kind, const FileLoc &from,
             const Loader *loader = nullptr)
      : path_(path), loader_(loader) {
    openText(in_, path, kind, from);
    buf_.resize(size_t(1) << 16);
    if (loader_) {
      std::error_code ec;
      uintmax_t size = fs::file_size(path, ec);
      progress_ = std::make_unique<Progress>("reading " + fs::path(path).filename().string(),
                                             ec ? 1 : uint64_t(size));
    }
  }

  // The next non-empty statement, comment stripped; false at the end of the file.
  bool next(std::string &stmt) {
    stmt.clear();
    bool pending = false;
    while (physical(raw_)) {
      if (!pending) stmtLine_ = line_;
      size_t hash = raw_.find('#');
      if (hash != std::string::npos) raw_.resize(hash);
      while (!raw_.empty() && isBlank(raw_.back())) raw_.pop_back();
      bool continues = !raw_.empty() && raw_.back() == '\\';
      if (continues) raw_.back() = ' ';
      if (stmt.size() + raw_.size() > kMaxLineBytes) tooLong(stmtLine_);
      stmt += raw_;
      pending = continues;
      if (continues) continue;
      if (stmt.find_first_not_of(" \t\v\f") == std::string::npos) {
        stmt.clear();
        continue;
      }
      return true;
    }
    if (pending)
      throw Error(FileLoc{path_, stmtLine_},
                  "line continuation '\\' at the end of the file (truncated file?)");
    return false;
  }

  FileLoc loc() const { return FileLoc{path_, stmtLine_}; }
  const std::string &path() const { return path_; }

  static bool isBlank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
  }

 private:
  int get() {
    if (pos_ == len_) {
      if (eof_) return -1;
      if (loader_) loader_->poll();
      in_.read(buf_.data(), static_cast<std::streamsize>(buf_.size()));
      len_ = static_cast<size_t>(in_.gcount());
      if (progress_) progress_->update(len_);
      pos_ = 0;
      if (len_ == 0) {
        eof_ = true;
        if (in_.bad()) throw Error(FileLoc{path_, line_}, "read error");
        return -1;
      }
    }
    return static_cast<unsigned char>(buf_[pos_++]);
  }
  int peek() {
    int c = get();
    if (c >= 0) --pos_;
    return c;
  }

  bool physical(std::string &out) {
    out.clear();
    int c = get();
    if (c < 0) return false;
    if (line_ == INT_MAX) throw Error(FileLoc{path_, line_}, "file has too many lines");
    ++line_;
    if (line_ == 1 && c == 0xEF && peek() == 0xBB) {  // UTF-8 byte order mark
      get();
      if (peek() == 0xBF) get();
      c = get();
    }
    for (; c >= 0; c = get()) {
      if (c == '\n') break;
      if (c == '\r') {
        if (peek() == '\n') get();
        break;
      }
      if ((c < 0x20 && c != '\t' && c != '\v' && c != '\f') || c == 0x7f) {
        char hex[16];
        std::snprintf(hex, sizeof hex, "0x%02x", c);
        throw Error(FileLoc{path_, line_, static_cast<int>(out.size()) + 1},
                    std::string(c == 0 ? "NUL byte" : "control byte ") + (c == 0 ? "" : hex) +
                        ": binary data, not a text file");
      }
      if (out.size() == kMaxLineBytes) tooLong(line_);
      out += static_cast<char>(c);
      // The ordinary bytes that follow in the buffer at once (the same tests as byte by byte)
      size_t run = pos_;
      while (run < len_ && ordinary(static_cast<unsigned char>(buf_[run]))) ++run;
      if (run > pos_) {
        if (out.size() + (run - pos_) > kMaxLineBytes) tooLong(line_);
        out.append(buf_.data() + pos_, run - pos_);
        pos_ = run;
      }
    }
    return true;
  }

  // Neither a line end nor a control byte
  static bool ordinary(unsigned char c) {
    return (c >= 0x20 && c != 0x7f) || c == '\t' || c == '\v' || c == '\f';
  }

  [[noreturn]] void tooLong(int line) {
    throw Error(FileLoc{path_, line}, "line longer than " + std::to_string(kMaxLineBytes >> 20) +
                                          " MiB (not a text model file?)");
  }

  std::ifstream in_;
  std::string path_;
  const Loader *loader_ = nullptr;
  std::unique_ptr<Progress> progress_;
  std::vector<char> buf_;
  std::string raw_;
  size_t pos_ = 0, len_ = 0;
  bool eof_ = false;
  int line_ = 0;
  int stmtLine_ = 0;
};

void tokenize(std::string_view s, std::vector<std::string_view> &out) {
  out.clear();
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && LineReader::isBlank(s[i])) ++i;
    size_t j = i;
    while (j < s.size() && !LineReader::isBlank(s[j])) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
}

// The text after the keyword, trimmed: names may contain blanks.
std::string restOf(std::string_view stmt, std::string_view keyword) {
  size_t start = stmt.find(keyword) + keyword.size();
  size_t b = stmt.find_first_not_of(" \t\r\v\f", start);
  if (b == std::string_view::npos) return {};
  size_t e = stmt.find_last_not_of(" \t\r\v\f");
  return std::string(stmt.substr(b, e - b + 1));
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char &c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// A finite double; throws naming the token and the statement.
double parseNumber(std::string_view tok, const FileLoc &loc, std::string_view what) {
  std::string_view s = tok;
  if (s.size() > 1 && s[0] == '+' && s[1] != '+' && s[1] != '-') s.remove_prefix(1);
  double v = 0.0;
  const char *end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, v);
  if (s.empty() || p != end || (ec != std::errc() && ec != std::errc::result_out_of_range))
    throw Error(loc, "bad number " + inQuotes(tok) + " in " + std::string(what));
  if (ec == std::errc::result_out_of_range) {
    std::string copy(s);
    v = std::strtod(copy.c_str(), nullptr);  // overflow gives inf; underflow 0 or a denormal
  }
  if (!std::isfinite(v))
    throw Error(loc, "number " + inQuotes(tok) + " in " + std::string(what) +
                         " is not finite (inf, nan or beyond the double range)");
  return v;
}

std::string plural(const char *what) {
  std::string w = what;
  return w == "vertex" ? "vertices" : w + "s";
}

// A 1-based or negative (relative) OBJ index into `count` elements defined so far, as 0-based.
size_t parseIndex(std::string_view tok, size_t count, const FileLoc &loc, const char *what) {
  int64_t idx = 0;
  auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), idx);
  if (ec != std::errc() || p != tok.data() + tok.size())
    throw Error(loc, std::string("bad ") + what + " index " + inQuotes(tok) + " in a face");
  if (idx == 0) throw Error(loc, std::string(what) + " index 0 in a face (OBJ indices start at 1)");
  if (idx > 0) {
    if (static_cast<uint64_t>(idx) > count)
      throw Error(loc, std::string(what) + " index " + std::to_string(idx) +
                           " is out of range: " + std::to_string(count) + " " +
                           (count == 1 ? std::string(what) : plural(what)) +
                           " defined so far in this file");
    return static_cast<size_t>(idx - 1);
  }
  if (static_cast<uint64_t>(-(idx + 1)) >= count)
    throw Error(loc, std::string("relative ") + what + " index " + std::to_string(idx) +
                         " reaches before the first " + what + " (" + std::to_string(count) +
                         " defined so far in this file)");
  return count - static_cast<size_t>(-idx);
}

// Kd / Ke / Ks: one value (grey) or three; nullopt for the spectral/xyz forms.
std::optional<RGB> parseColor(const std::vector<std::string_view> &tok, const FileLoc &loc) {
  std::string what = "'";  // appended, not operator+: GCC 12 -Wrestrict false positive
  what.append(tok[0]).append("'");
  if (tok.size() >= 2 && (lower(tok[1]) == "spectral" || lower(tok[1]) == "xyz"))
    return std::nullopt;
  if (tok.size() != 2 && tok.size() != 4)
    throw Error(loc, what + " needs 1 or 3 numbers, got " + std::to_string(tok.size() - 1));
  RGB c(parseNumber(tok[1], loc, what));
  if (tok.size() == 4) {
    c.g = parseNumber(tok[2], loc, what);
    c.b = parseNumber(tok[3], loc, what);
  }
  return c;
}

bool isIgnoredObjKeyword(std::string_view kw) {
  static constexpr std::array<std::string_view, 13> kIgnored = {
      "s",        "mg",         "lod",       "maplib", "usemap", "bevel", "c_interp",
      "d_interp", "shadow_obj", "trace_obj", "ctech",  "stech",  "vp"};
  return std::find(kIgnored.begin(), kIgnored.end(), kw) != kIgnored.end();
}

bool isFreeFormKeyword(std::string_view kw) {
  static constexpr std::array<std::string_view, 13> kFreeForm = {
      "cstype", "deg",  "bmat", "step", "curv", "curv2", "surf",
      "parm",   "trim", "hole", "scrv", "sp",   "end"};
  return std::find(kFreeForm.begin(), kFreeForm.end(), kw) != kFreeForm.end() || kw == "con";
}

// ---------------------------------------------------------------------------------------------
// MTL

struct MtlMaterial {
  Material m;
  bool hasKd = false;
  RGB ks{0.0};
  // Thin glass (finishMaterial): the opacity `d` (dissolve) or `Tr` (its complement, read when
  // there is no `d`), and the transmission filter `Tf`, each with its line
  std::optional<double> d, tr;
  std::optional<RGB> tf;
  FileLoc dLoc, trLoc;
  std::vector<std::string> ignored;
  FileLoc ignoredLoc;
};

// The options of a texture statement (map_Kd -s 2 2 -o 0.5 0 file.png): their number of
// arguments; -s and -o take 1 to 3 numbers and are applied, the others are read and ignored.
struct TextureOption {
  std::string_view name;
  size_t minArgs, maxArgs;
};
constexpr std::array<TextureOption, 13> kTextureOptions = {{{"s", 1, 3},
                                                            {"o", 1, 3},
                                                            {"t", 1, 3},
                                                            {"mm", 2, 2},
                                                            {"bm", 1, 1},
                                                            {"boost", 1, 1},
                                                            {"texres", 1, 1},
                                                            {"blendu", 1, 1},
                                                            {"blendv", 1, 1},
                                                            {"cc", 1, 1},
                                                            {"clamp", 1, 1},
                                                            {"imfchan", 1, 1},
                                                            {"type", 1, 1}}};

bool isNumberToken(std::string_view t) {
  double v = 0.0;
  if (!t.empty() && t[0] == '+') t.remove_prefix(1);
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return !t.empty() && p == t.data() + t.size() && ec == std::errc();
}

// map_Kd / map_d: options, then the file name (the rest of the statement, which may hold
// blanks), resolved against the MTL file's folder. An unreadable image is a warning and leaves
// the map absent.
TextureMap parseTextureStatement(Loader &loader, const std::string &stmt,
                                 const std::vector<std::string_view> &tok, const fs::path &dir,
                                 const FileLoc &loc) {
  TextureMap map;
  const std::string keyword(tok[0]);
  size_t i = 1;
  while (i < tok.size() && tok[i].size() > 1 && tok[i][0] == '-' &&
         std::isalpha(static_cast<unsigned char>(tok[i][1]))) {
    const std::string name = lower(tok[i].substr(1));
    auto opt = std::find_if(kTextureOptions.begin(), kTextureOptions.end(),
                            [&](const TextureOption &o) { return o.name == name; });
    if (opt == kTextureOptions.end()) {
      if (loader.ignoredTextureOptions.insert("-" + name).second)
        loader.warn("ignored-texture-option",
                    "unknown texture option " + inQuotes(tok[i]) + " ignored (reported once)", loc);
      ++i;
      continue;
    }
    size_t args = 0;
    const bool numeric = name == "s" || name == "o" || name == "t" || name == "mm" ||
                         name == "bm" || name == "boost" || name == "texres";
    while (args < opt->maxArgs && i + 1 + args < tok.size() &&
           (!numeric || isNumberToken(tok[i + 1 + args])))
      ++args;
    // The last token is the file name, never an argument
    if (i + 1 + args >= tok.size()) args = std::min(args, tok.size() - i - 2);
    if (args < opt->minArgs)
      throw Error(loc, "'" + keyword + "' option " + inQuotes(tok[i]) + " needs " +
                           std::to_string(opt->minArgs) +
                           (opt->minArgs == opt->maxArgs ? "" : " or more") +
                           " values before "
                           "the file name");
    if (name == "s" || name == "o") {
      Vec2 v(parseNumber(tok[i + 1], loc, "'" + keyword + " -" + name + "'"));
      if (args >= 2)
        v.y = parseNumber(tok[i + 2], loc, "'" + keyword + " -" + name + "'");
      else
        v.y = name == "s" ? v.x : 0.0;
      if (name == "s" && (v.x == 0.0 || v.y == 0.0))
        throw Error(loc, "'" + keyword +
                             " -s': a texture scale of 0 maps the surface onto one "
                             "point");
      (name == "s" ? map.scale : map.offset) = v;
    } else if (loader.ignoredTextureOptions.insert("-" + name).second) {
      loader.warn("ignored-texture-option",
                  "texture option " + inQuotes("-" + name) +
                      " is not supported and ignored "
                      "(reported once; -s and -o are applied)",
                  loc);
    }
    i += 1 + args;
  }
  if (i >= tok.size()) throw Error(loc, "'" + keyword + "' without a file name");
  std::string name = stmt.substr(size_t(tok[i].data() - stmt.data()));
  name.erase(name.find_last_not_of(" \t\r\v\f") + 1);
  std::error_code ec;
  fs::path file = (dir / name).lexically_normal();
  if (!fs::exists(file, ec) && name.find('\\') != std::string::npos) {
    std::string alt = name;
    std::replace(alt.begin(), alt.end(), '\\', '/');
    if (fs::exists(dir / alt, ec)) file = (dir / alt).lexically_normal();
  }
  map.texture = loader.textureFromFile(file.string(), loc);
  return map;
}

// A value of d, Tr or Tf: in [0, 1], or an error at its line
double unitFraction(double v, const std::string &material, const std::string &key,
                    const FileLoc &loc) {
  if (v >= 0.0 && v <= 1.0) return v;
  throw Error(loc, "material " + inQuotes(material) + ": " +
                       (key == "Tf" ? "'Tf' has " + fmtNumber(v) + ", "
                                    : "'" + key + " " + fmtNumber(v) + "' is ") +
                       "outside [0, 1] (" +
                       (key == "Tf"  ? std::string("the fraction of each channel that passes")
                        : key == "d" ? std::string("the opacity: 1 opaque, 0 clear")
                                     : std::string("the transparency, 1 - d")) +
                       ")");
}

// Dissolve as thin glass: a material of opacity d reflects d Kd and passes (1 - d) Tf straight
// through (Material::transmittance), so reflectance + transmittance stays within 1.
void applyDissolve(Loader &loader, MtlMaterial &cur) {
  Material &m = cur.m;
  double d = 1.0;
  FileLoc loc = cur.dLoc;
  if (cur.d) {
    d = *cur.d;
    if (cur.tr && std::abs(*cur.tr - (1.0 - d)) > 1e-6)
      loader.diagnose(Severity::Warning, "mtl-dissolve-conflict",
                      "material " + inQuotes(m.name) + ": 'Tr " + fmtNumber(*cur.tr) +
                          "' disagrees with 'd " + fmtNumber(d) + "' (line " +
                          std::to_string(cur.dLoc.line) +
                          "; Tr = 1 - d); exporters differ on Tr, so d is taken",
                      cur.trLoc, m.name, -1, *cur.tr);
  } else if (cur.tr) {
    d = 1.0 - *cur.tr;
    loc = cur.trLoc;
  }
  if (d >= 1.0) return;
  const RGB tf = cur.tf.value_or(RGB(1.0));
  const RGB rho = d * m.reflectance;
  m.reflectance = rho;
  m.transmittance = (1.0 - d) * tf;
  const RGB &t = m.transmittance;
  loader.diagnose(
      Severity::Info, "mtl-transmittance",
      "material " + inQuotes(m.name) + ": opacity " + fmtNumber(d) +
          (cur.d ? " ('d')" : " (1 - 'Tr')") + " makes it thin glass passing (1 - d) Tf = (" +
          fmtNumber(t.r) + ", " + fmtNumber(t.g) + ", " + fmtNumber(t.b) + ") and reflecting " +
          (m.diffuseMap.present() ? fmtNumber(d) + " times its texture"
                                  : "d Kd = (" + fmtNumber(rho.r) + ", " + fmtNumber(rho.g) + ", " +
                                        fmtNumber(rho.b) + ")"),
      loc, m.name, -1, d);
}

void finishMaterial(Loader &loader, MtlMaterial &cur) {
  Material &m = cur.m;
  if (m.diffuseMap.present()) {
    // The texture is the reflectance; Kd (often the texture's mean colour) is the fallback
    // used when the image cannot be read
    m.reflectance = RGB(1.0);
    const Texture &t = loader.scene.textures[size_t(m.diffuseMap.texture)];
    if (!m.alphaMap.present() && t.hasAlpha) m.alphaFromDiffuse = true;
  } else if (!cur.hasKd) {
    m.reflectance = RGB(0.5);
    loader.diagnose(Severity::Warning, "missing-kd",
                    "material " + inQuotes(m.name) + " has no Kd; it gets reflectance 0.5", m.loc,
                    m.name);
  }
  if (maxComponent(m.reflectance) <= 1e-3 && maxComponent(cur.ks) > 0.0)
    loader.diagnose(Severity::Warning, "specular-material",
                    "material " + inQuotes(m.name) + " is specular only (Kd ~ 0, Ks " +
                        fmtNumber(maxComponent(cur.ks)) +
                        "): a diffuse engine does not model Ks, so it renders black",
                    m.loc, m.name, -1, maxComponent(cur.ks));
  applyDissolve(loader, cur);
  if (!cur.ignored.empty()) {
    std::string keys;
    for (const std::string &k : cur.ignored) keys += (keys.empty() ? "" : ", ") + k;
    loader.diagnose(Severity::Info, "ignored-key",
                    "material " + inQuotes(m.name) +
                        ": keys a diffuse engine does not model are "
                        "ignored: " +
                        keys,
                    cur.ignoredLoc, m.name, -1, static_cast<double>(cur.ignored.size()));
  }
  loader.addMaterial(std::move(m));
}

void readMtl(Loader &loader, const std::string &path, const FileLoc &from) {
  std::error_code ec;
  fs::path canonical = fs::weakly_canonical(path, ec);
  LineReader reader(path, "MTL", from);
  if (!loader.firstLoad(ec ? path : canonical.string())) return;

  std::string stmt;
  std::vector<std::string_view> tok;
  std::optional<MtlMaterial> cur;
  bool warnedOutside = false;
  while (reader.next(stmt)) {
    tokenize(stmt, tok);
    if (tok.empty()) continue;
    const FileLoc loc = reader.loc();
    std::string key = lower(tok[0]);
    if (key == "newmtl") {
      if (cur) finishMaterial(loader, *cur);
      cur.emplace();
      cur->m.name = restOf(stmt, tok[0]);
      cur->m.loc = loc;
      if (cur->m.name.empty()) throw Error(loc, "'newmtl' without a material name");
      continue;
    }
    if (!cur) {
      if (!warnedOutside)
        loader.warn("mtl-outside-material",
                    "MTL statement " + inQuotes(tok[0]) + " before any 'newmtl' is ignored", loc);
      warnedOutside = true;
      continue;
    }
    // A colour statement's value, or none (with a warning) if it is a form hrad does not read
    auto color = [&]() {
      std::optional<RGB> c = parseColor(tok, loc);
      if (!c)
        loader.diagnose(Severity::Warning, "unsupported-color",
                        "material " + inQuotes(cur->m.name) + ": '" + std::string(tok[0]) + " " +
                            std::string(tok[1]) + "' is not supported; the key is ignored",
                        loc, cur->m.name);
      return c;
    };
    if (key == "kd" || key == "ke") {
      const std::optional<RGB> c = color();
      if (!c) continue;
      if (key == "kd") {
        cur->hasKd = true;
        cur->m.reflectance = *c;
        checkReflectance(loader, cur->m.reflectance, cur->m.name, loc);
      } else {
        if (std::min({c->r, c->g, c->b}) < 0.0)
          throw Error(loc, "material " + inQuotes(cur->m.name) + ": negative emission 'Ke'");
        cur->m.emission = *c;
      }
      continue;
    }
    if (key == "d" || key == "tr") {
      // d [-halo] v: the opacity; Tr v: its complement
      size_t i = 1;
      const bool halo = key == "d" && tok.size() >= 2 && lower(tok[1]) == "-halo";
      if (halo) ++i;
      const std::string name = key == "d" ? "d" : "Tr";
      if (tok.size() != i + 1)
        throw Error(loc, "material " + inQuotes(cur->m.name) + ": '" + name +
                             "' needs one number, got " + std::to_string(tok.size() - i));
      const double v =
          unitFraction(parseNumber(tok[i], loc, "'" + name + "'"), cur->m.name, name, loc);
      if (halo)
        loader.diagnose(Severity::Warning, "mtl-dissolve-halo",
                        "material " + inQuotes(cur->m.name) +
                            ": 'd -halo' (dissolve that grows toward the silhouette) is read as "
                            "a uniform opacity d " +
                            fmtNumber(v),
                        loc, cur->m.name, -1, v);
      (key == "d" ? cur->d : cur->tr) = v;
      (key == "d" ? cur->dLoc : cur->trLoc) = loc;
      continue;
    }
    if (key == "tf") {
      const std::optional<RGB> c = color();
      if (!c) continue;
      for (int ch = 0; ch < 3; ++ch) unitFraction((*c)[ch], cur->m.name, "Tf", loc);
      cur->tf = *c;
      continue;
    }
    if (key == "map_kd" || key == "map_d") {
      TextureMap map = parseTextureStatement(loader, stmt, tok, fs::path(path).parent_path(), loc);
      (key == "map_kd" ? cur->m.diffuseMap : cur->m.alphaMap) = map;
      continue;
    }
    if (key == "ks" && tok.size() >= 2) {
      try {
        if (auto c = parseColor(tok, loc)) cur->ks = *c;
      } catch (const Error &) {
        // Ks is only read for the specular-material hint; a bad value is just ignored.
      }
    }
    std::string name(tok[0]);
    if (std::find(cur->ignored.begin(), cur->ignored.end(), name) == cur->ignored.end()) {
      if (cur->ignored.empty()) cur->ignoredLoc = loc;
      if (cur->ignored.size() < 64) cur->ignored.push_back(name.substr(0, 40));
    }
  }
  if (cur) finishMaterial(loader, *cur);
}

// The MTL files of one `mtllib`: the whole rest of the line if that names a file (names with
// blanks), else one file per token; a Windows separator is tried as '/' too.
std::vector<std::string> mtlPaths(const fs::path &dir, const std::string &rest,
                                  const std::vector<std::string_view> &tok) {
  auto resolve = [&](std::string name, std::string &found) {
    std::error_code ec;
    found = (dir / name).lexically_normal().string();
    if (fs::is_regular_file(found, ec)) return true;
    if (name.find('\\') == std::string::npos) return false;
    std::replace(name.begin(), name.end(), '\\', '/');
    std::string alt = (dir / name).lexically_normal().string();
    if (!fs::is_regular_file(alt, ec)) return false;
    found = alt;
    return true;
  };
  std::string found;
  if (tok.size() > 2 && resolve(rest, found)) return {found};
  std::vector<std::string> out;
  for (size_t i = 1; i < tok.size(); ++i) {
    resolve(std::string(tok[i]), found);
    out.push_back(found);
  }
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// OBJ

namespace {

// The first place and the number of occurrences of a kind of statement hrad skips.
struct Seen {
  FileLoc first;
  size_t count = 0;
};

// A usemtl statement. Names are resolved at the end of the file, so that an mtllib may follow
// them.
struct Slot {
  std::string name;
  FileLoc loc;
};

// What the statements of one OBJ file build up, shared by the stages of parseObj.
struct ObjParse {
  ObjModel model;
  std::string stem;
  size_t nVertices = 0, nTexcoords = 0, nNormals = 0;
  std::string objectName;
  uint32_t object = kInvalidId;
  std::vector<Slot> slots;
  uint32_t slot = kInvalidId;
  std::map<std::string, Seen> unknown;
  Seen pointsLines, freeForm, colors, partialUvs;
};

void parseObjVertex(ObjParse &st, const std::vector<std::string_view> &tok, const FileLoc &loc) {
  size_t n = tok.size() - 1;
  if (n != 3 && n != 4 && n != 6 && n != 7)
    throw Error(loc, "vertex 'v' needs 3 coordinates (x y z [w]), got " + std::to_string(n));
  Vec3 p(parseNumber(tok[1], loc, "'v'"), parseNumber(tok[2], loc, "'v'"),
         parseNumber(tok[3], loc, "'v'"));
  for (size_t i = 4; i < tok.size(); ++i) parseNumber(tok[i], loc, "'v'");
  if (n >= 6 && st.colors.count++ == 0) st.colors.first = loc;
  if (st.model.positions.size() >= kInvalidId - 1) throw Error(loc, "too many vertices");
  st.model.positions.push_back(p);
  ++st.nVertices;
}

void parseObjTexcoord(ObjParse &st, const std::vector<std::string_view> &tok, const FileLoc &loc) {
  size_t n = tok.size() - 1;
  if (n < 1 || n > 3)
    throw Error(
        loc, "texture coordinate 'vt' needs 1 to 3 numbers (u [v [w]]), got " + std::to_string(n));
  Vec2 uv(parseNumber(tok[1], loc, "'vt'"), n >= 2 ? parseNumber(tok[2], loc, "'vt'") : 0.0);
  if (n == 3) parseNumber(tok[3], loc, "'vt'");
  if (st.model.uvs.size() >= kInvalidId - 1) throw Error(loc, "too many texture coordinates");
  st.model.uvs.push_back(uv);
  ++st.nTexcoords;
}

// Parses one v, v/vt, v//vn or v/vt/vn reference of a face and returns its vertex index; `uv` is
// its texture coordinate index, or kInvalidId.
uint32_t parseObjFaceRef(const ObjParse &st, std::string_view ref, const FileLoc &loc,
                         uint32_t &uv) {
  std::array<std::string_view, 3> part;
  size_t nParts = 0;
  size_t start = 0;
  while (true) {
    size_t slash = ref.find('/', start);
    if (nParts == 3) throw Error(loc, "malformed vertex reference " + inQuotes(ref) + " in a face");
    part[nParts++] = ref.substr(start, slash == std::string_view::npos ? slash : slash - start);
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
  bool ok =
      !part[0].empty() && (nParts < 3 || !part[2].empty()) && (nParts != 2 || !part[1].empty());
  if (!ok)
    throw Error(loc, "malformed vertex reference " + inQuotes(ref) +
                         " in a face (expected v, v/vt, v//vn or v/vt/vn)");
  size_t v = parseIndex(part[0], st.nVertices, loc, "vertex");
  uv = kInvalidId;
  if (nParts >= 2 && !part[1].empty())
    uv = static_cast<uint32_t>(parseIndex(part[1], st.nTexcoords, loc, "texture coordinate"));
  if (nParts == 3) parseIndex(part[2], st.nNormals, loc, "normal");
  return static_cast<uint32_t>(v);
}

void parseObjFace(Loader &loader, ObjParse &st, const std::vector<std::string_view> &tok,
                  const FileLoc &loc) {
  InputFace face;
  face.loc = loc;
  face.vertices.reserve(tok.size() - 1);
  face.uvs.reserve(tok.size() - 1);
  bool allUvs = true;
  for (size_t i = 1; i < tok.size(); ++i) {
    uint32_t uv = kInvalidId;
    face.vertices.push_back(parseObjFaceRef(st, tok[i], loc, uv));
    allUvs = allUvs && uv != kInvalidId;
    face.uvs.push_back(uv);
  }
  // Texture coordinates on some corners only: the face has none
  if (!allUvs) {
    if (!face.uvs.empty() &&
        std::any_of(face.uvs.begin(), face.uvs.end(), [](uint32_t t) { return t != kInvalidId; }))
      if (st.partialUvs.count++ == 0) st.partialUvs.first = loc;
    face.uvs = {};
  }
  if (face.vertices.size() < 3)
    throw Error(loc, "face with " + std::to_string(face.vertices.size()) +
                         " vertices (a face needs at least 3)");
  if (st.model.faces.size() >= kInvalidId - 1) throw Error(loc, "too many faces");
  if (st.object == kInvalidId) st.object = loader.objectId(st.objectName);
  face.object = st.object;
  face.material = st.slot;
  st.model.faces.push_back(std::move(face));
}

void parseObjUsemtl(Loader &loader, ObjParse &st, const std::string &name, const FileLoc &loc) {
  if (name.empty()) {
    loader.warn("usemtl-without-name",
                "'usemtl' without a material name: the following faces get the default material",
                loc);
    st.slot = kInvalidId;
  } else {
    st.slot = static_cast<uint32_t>(st.slots.size());
    st.slots.push_back({name, loc});
  }
}

void noteUnknownObjStatement(ObjParse &st, std::string_view kw, const FileLoc &loc) {
  auto it = st.unknown.find(std::string(kw));
  if (it == st.unknown.end()) {
    if (st.unknown.size() == kMaxUnknownKeywords)
      throw Error(loc, "more than " + std::to_string(kMaxUnknownKeywords) +
                           " different unknown statements (this one: " + inQuotes(kw) +
                           "): not an OBJ file?");
    it = st.unknown.emplace(std::string(kw), Seen{loc, 0}).first;
  }
  ++it->second.count;
}

// Dispatches one statement on its keyword.
void parseObjStatement(Loader &loader, ObjParse &st, const fs::path &dir, const std::string &stmt,
                       const std::vector<std::string_view> &tok, const FileLoc &loc) {
  const std::string_view kw = tok[0];
  if (kw == "v") {
    parseObjVertex(st, tok, loc);
  } else if (kw == "vt") {
    parseObjTexcoord(st, tok, loc);
  } else if (kw == "vn") {
    ++st.nNormals;
  } else if (kw == "f") {
    parseObjFace(loader, st, tok, loc);
  } else if (kw == "o" || kw == "g") {
    std::string name = restOf(stmt, kw);
    st.objectName = name.empty() ? st.stem : name;
    st.object = kInvalidId;
  } else if (kw == "usemtl") {
    parseObjUsemtl(loader, st, restOf(stmt, kw), loc);
  } else if (kw == "mtllib") {
    if (tok.size() < 2) throw Error(loc, "'mtllib' without a file name");
    for (const std::string &mtl : mtlPaths(dir, restOf(stmt, kw), tok)) readMtl(loader, mtl, loc);
  } else if (kw == "p" || kw == "l") {
    if (st.pointsLines.count++ == 0) st.pointsLines.first = loc;
  } else if (isFreeFormKeyword(kw)) {
    if (st.freeForm.count++ == 0) st.freeForm.first = loc;
  } else if (!isIgnoredObjKeyword(kw)) {
    noteUnknownObjStatement(st, kw, loc);
  }
}

// Resolves the material slots of this file's faces.
void resolveObjMaterials(Loader &loader, ObjParse &st) {
  std::vector<uint32_t> slotMaterial(st.slots.size(), kInvalidId);
  size_t noMaterial = 0;
  FileLoc firstNoMaterial;
  for (InputFace &face : st.model.faces) {
    uint32_t s = face.material;
    if (s == kInvalidId) {
      if (noMaterial++ == 0) firstNoMaterial = face.loc;
      face.material = loader.defaultMaterial();
      continue;
    }
    if (slotMaterial[s] == kInvalidId) {
      std::optional<uint32_t> m = loader.findMaterial(st.slots[s].name);
      if (!m) {
        std::string known = loader.materialNames();
        throw Error(
            st.slots[s].loc,
            "usemtl " + inQuotes(st.slots[s].name) + ": unknown material (" +
                (known.empty() ? std::string("no materials are defined") : "defined: " + known) +
                ")");
      }
      slotMaterial[s] = *m;
    }
    face.material = slotMaterial[s];
  }

  if (noMaterial > 0)
    loader.warn("no-material",
                std::to_string(noMaterial) + " face" + (noMaterial == 1 ? " has" : "s have") +
                    " no usemtl; they get the default white material (Kd 0.5)",
                firstNoMaterial);
}

// Reports what the file held that hrad skipped.
void reportObjSkipped(Loader &loader, const ObjParse &st, const std::string &path) {
  if (st.model.faces.empty()) loader.warn("no-faces", "this OBJ file has no faces", FileLoc{path});
  if (st.pointsLines.count > 0)
    loader.diagnose(Severity::Info, "points-lines-skipped",
                    std::to_string(st.pointsLines.count) +
                        " point/line statements ('p', 'l') skipped: hrad reads only faces",
                    st.pointsLines.first, {}, -1, static_cast<double>(st.pointsLines.count));
  if (st.freeForm.count > 0)
    loader.warn("free-form-ignored",
                std::to_string(st.freeForm.count) +
                    " free-form curve/surface statements ignored: hrad reads only polygons",
                st.freeForm.first);
  if (st.partialUvs.count > 0)
    loader.warn("partial-texcoords",
                std::to_string(st.partialUvs.count) +
                    " faces give texture coordinates on some corners only; they are read "
                    "without texture coordinates (first here)",
                st.partialUvs.first);
  if (st.colors.count > 0)
    loader.diagnose(Severity::Info, "vertex-colors-ignored",
                    std::to_string(st.colors.count) + " vertices carry colours, which are ignored",
                    st.colors.first);
  for (const auto &[kw, seen] : st.unknown)
    loader.warn("unknown-statement",
                "unknown statement " + inQuotes(kw) + " ignored (" + std::to_string(seen.count) +
                    (seen.count == 1 ? " time)" : " times, first here)"),
                seen.first);
}

}  // namespace

ObjModel parseObj(Loader &loader, const std::string &path) {
  ObjParse st;
  LineReader reader(path, "OBJ", FileLoc{}, &loader);
  const fs::path dir = fs::path(path).parent_path();
  st.stem = fs::path(path).stem().string();
  if (st.stem.empty()) st.stem = "object";
  st.objectName = st.stem;

  std::string stmt;
  std::vector<std::string_view> tok;
  while (reader.next(stmt)) {
    tokenize(stmt, tok);
    if (tok.empty()) continue;
    const FileLoc loc = reader.loc();
    parseObjStatement(loader, st, dir, stmt, tok, loc);
  }

  resolveObjMaterials(loader, st);
  reportObjSkipped(loader, st, path);
  return std::move(st.model);
}

void appendInputFaces(Loader &loader, const std::string &path, const std::vector<Vec3> &positions,
                      const std::vector<Vec2> &uvs, std::vector<InputFace> &&faces,
                      const std::function<Vec3(const Vec3 &)> &place, bool mirrors) {
  InputMesh &input = loader.scene.input;
  if (input.positions.size() + positions.size() >= kInvalidId - 1)
    throw Error(FileLoc{path}, "too many vertices in the scene");
  if (input.faces.size() + faces.size() >= kInvalidId - 1)
    throw Error(FileLoc{path}, "too many faces in the scene");
  if (input.uvs.size() + uvs.size() >= kInvalidId - 1)
    throw Error(FileLoc{path}, "too many texture coordinates in the scene");
  const auto base = static_cast<uint32_t>(input.positions.size());
  const auto uvBase = static_cast<uint32_t>(input.uvs.size());
  input.positions.reserve(input.positions.size() + positions.size());
  for (const Vec3 &p : positions) input.positions.push_back(place(p));
  input.uvs.insert(input.uvs.end(), uvs.begin(), uvs.end());
  for (InputFace &face : faces) {
    if (base > 0)
      for (uint32_t &v : face.vertices) v += base;
    if (uvBase > 0)
      for (uint32_t &t : face.uvs) t += uvBase;
    if (mirrors) {
      std::reverse(face.vertices.begin(), face.vertices.end());
      std::reverse(face.uvs.begin(), face.uvs.end());
    }
  }
  if (input.faces.empty()) {
    input.faces = std::move(faces);
  } else {
    input.faces.reserve(input.faces.size() + faces.size());
    std::move(faces.begin(), faces.end(), std::back_inserter(input.faces));
  }
}

void appendInputFaces(Loader &loader, const std::string &path, const std::vector<Vec3> &positions,
                      const std::vector<Vec2> &uvs, const std::vector<InputFace> &faces,
                      const std::function<Vec3(const Vec3 &)> &place, bool mirrors) {
  appendInputFaces(loader, path, positions, uvs, std::vector<InputFace>(faces), place, mirrors);
}

void addObjInstance(Loader &loader, const ObjModel &model, const std::string &path,
                    const Transform &transform) {
  appendInputFaces(
      loader, path, model.positions, model.uvs, model.faces,
      [&](const Vec3 &p) { return transform.apply(p); }, transform.mirrors());
}

void addObjInstance(Loader &loader, ObjModel &&model, const std::string &path,
                    const Transform &transform) {
  appendInputFaces(
      loader, path, model.positions, model.uvs, std::move(model.faces),
      [&](const Vec3 &p) { return transform.apply(p); }, transform.mirrors());
}

void readObj(Loader &loader, const std::string &path, const Transform &transform) {
  addObjInstance(loader, parseObj(loader, path), path, transform);  // (taking its faces over)
}

}  // namespace hrad::detail
