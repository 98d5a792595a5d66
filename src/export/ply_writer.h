// A small PLY 1.0 record writer shared by the mesh and link exports (private to hrad_export).
//
// Values are appended field by field in header order; ascii writes one record per line (floats
// with 9 significant digits, exact for float), binary writes little-endian bytes.
#pragma once

#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "export/diagnostics.h"

namespace hrad::detail {

class PlyRecords {
 public:
  explicit PlyRecords(bool ascii) : ascii_(ascii) {}

  void u8(uint8_t v) {
    if (ascii_)
      text(std::to_string(unsigned(v)));
    else
      bytes(&v, 1);
  }
  void i32(int32_t v) {
    if (ascii_)
      text(std::to_string(v));
    else
      bytes(&v, 4);
  }
  void f32(double v) {
    float f = float(v);
    if (ascii_) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.9g", double(f));
      text(buf);
    } else {
      bytes(&f, 4);
    }
  }
  void endRecord() {
    if (ascii_) out_ += '\n';
    first_ = true;
  }
  const std::string &data() const { return out_; }
  static const char *format(bool ascii) {
    return ascii ? "format ascii 1.0\n" : "format binary_little_endian 1.0\n";
  }

 private:
  static_assert(std::endian::native == std::endian::little, "binary PLY assumes little endian");
  void text(const std::string &s) {
    if (!first_) out_ += ' ';
    out_ += s;
    first_ = false;
  }
  void bytes(const void *p, size_t n) { out_.append(static_cast<const char *>(p), n); }

  bool ascii_;
  bool first_ = true;
  std::string out_;
};

}  // namespace hrad::detail

namespace hrad {
struct LinkSelection;
// The PLY half of writeLinks (export.h).
void writeLinksPLY(const Diagnostics &d, const LinkSelection &links, const std::string &path,
                   bool ascii);
}  // namespace hrad
