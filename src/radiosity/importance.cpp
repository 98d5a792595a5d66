// The importance density of views on the element hierarchy: the reversed push-pull gather.
#include "radiosity/importance.h"

#include <algorithm>
#include <cmath>

namespace hrad {

bool sameView(const Camera &a, const Camera &b) {
  const double scale = std::max(glm::length(a.target - a.eye), glm::length(b.target - b.eye));
  auto close = [](double x, double y, double s) { return std::abs(x - y) <= 1e-9 * s; };
  auto closeVec = [&](const Vec3 &x, const Vec3 &y, double s) {
    return close(x.x, y.x, s) && close(x.y, y.y, s) && close(x.z, y.z, s);
  };
  auto unit = [](const Vec3 &v) {
    const double n = glm::length(v);
    return n > 0.0 ? v / n : v;
  };
  const double aspectA = a.width > 0 && a.height > 0 ? double(a.width) / a.height : 0.0;
  const double aspectB = b.width > 0 && b.height > 0 ? double(b.width) / b.height : 0.0;
  return closeVec(a.eye, b.eye, scale) && closeVec(a.target, b.target, scale) &&
         closeVec(unit(a.up), unit(b.up), 1.0) && close(a.vfovDeg, b.vfovDeg, a.vfovDeg) &&
         close(aspectA, aspectB, std::max(aspectA, 1.0));
}

std::vector<float> importanceDensity(const Hierarchy &h, const std::vector<Link> &links,
                                     const std::vector<double> &reflectance,
                                     const std::vector<ImportanceSample> &samples) {
  const uint32_t n = uint32_t(h.size());
  std::vector<float> out(n, 0.0f);
  if (samples.empty()) return out;
  // The direct density of each leaf: the weights of the rays that meet it over its area
  std::vector<double> direct(n, 0.0);
  for (const ImportanceSample &s : samples) direct[h.findLeaf(s.patch, s.q)] += s.weight;
  for (uint32_t id = 0; id < n; ++id)
    if (direct[id] > 0.0) direct[id] /= h[id].area;

  // y: leaves the direct density plus what they and their ancestors gathered; interior elements
  // the area average of their leaves (children have larger ids than their parents)
  std::vector<double> y(n, 0.0), gathered(n, 0.0), down(n, 0.0);
  auto pushPull = [&]() {
    double change = 0.0, largest = 0.0;
    for (uint32_t id = 0; id < n; ++id) {
      const uint32_t p = h[id].parent;
      down[id] = gathered[id] + (p == kInvalidId ? 0.0 : down[p]);
    }
    for (uint32_t id = n; id-- > 0;) {
      const Element &e = h[id];
      if (e.isLeaf()) {
        const double v = direct[id] + down[id];
        change = std::max(change, std::abs(v - y[id]));
        largest = std::max(largest, v);
        y[id] = v;
      }
      if (e.parent != kInvalidId) {
        // The parent's average is built from its children, all of larger id: reset by the first
        if (id == h[e.parent].firstChild + h[e.parent].childCount - 1u) y[e.parent] = 0.0;
        y[e.parent] += y[id] * (e.area / h[e.parent].area);
      }
    }
    return largest > 0.0 ? change / largest : 0.0;
  };
  // The children of an interior element are visited last-first (descending ids), so its sum is
  // reset at its last child; before the first sweep every interior sum starts at 0 as well
  pushPull();
  constexpr int kMaxSweeps = 200;
  constexpr double kTolerance = 1e-3;
  for (int sweep = 0; sweep < kMaxSweeps; ++sweep) {
    // A link r <- s carries the importance of r back to s, reflected by r: per unit area of s,
    // F_sr rho_r y_r = F_rs (A_r / A_s) rho_r y_r
    std::fill(gathered.begin(), gathered.end(), 0.0);
    for (const Link &l : links) {
      const Element &r = h[l.receiver];
      gathered[l.source] +=
          double(l.F) * (r.area / h[l.source].area) * reflectance[r.patch] * y[l.receiver];
    }
    if (pushPull() < kTolerance) break;
  }
  for (uint32_t id = 0; id < n; ++id) out[id] = float(y[id]);
  return out;
}

}  // namespace hrad
