// Clusters: a bounding-volume hierarchy over the root patches, so that groups of patches that
// exchange little light are linked once instead of pair by pair (Smits, Arvo, Greenberg 1994;
// Sillion 1995). Without them the first refinement pass estimates every pair of root patches,
// and links and memory grow with the square of the polygon count.
//
// A cluster link r <- S goes from a node S (a group of patches) to one patch r, and carries
// F(r <- s) = V * k * f_s from every patch s of S: f_s the far-field factor of
// forEachSourcePatch, k the closed-form form factor from r to S's patches over the sum of the
// f_s (the far-field kernel alone is biased by about (radius / distance)^2, and a receiver that
// gathers on many such links adds those biases up), V the kernel-weighted visible fraction of
// sampled pairs of points from r to S, the source's points drawn by the light they send (its
// form-factor sum uses a V drawn by f_s alone). A link costs a few pieces per gather. Receivers are
// always single patches: a group of receivers would share one visibility, wrong for a patch hidden
// from the source (a ceiling just above a lamp), and their irradiance is what the mesh is refined
// for.
//
// A pair is linked when both hold for it:
//   far field: radius(R) + radius(S) <= kFarField * |center(R) - center(S)|, or, for a single
//     patch R receiving without groups (ClusterTree::kSmallSource), radius(S) alone within
//     kFarField of that distance and at most half radius(R), S of at most 256 patches (k is
//     then found by reciprocity, from S's patches to R's outline)
//   negligible: A_R P_S / (pi d_min^2) <= threshold (the power that can arrive, reflected or not:
//     a black receiver's irradiance is an output too)
// with P_S the luminance of the power leaving S (an upper bound on the power S can send to any
// point is P_S / (pi d_min^2), d_min the distance between the nodes' boxes), so the error of the
// approximation, at most the transfer itself, is below the error threshold of one element link.
// Otherwise the receiver node is split down to single patches, then the source; two single
// patches become a candidate element link, refined by the oracle as before. A link is split
// too where k is far from 1 (ClusterLinks::farFieldHolds, cluster_links.h): the far field then
// cannot share out the light (a receiver whose centroid lies in the plane of source patches its
// quadrature points see from the front).
#pragma once

#include "core/error.h"
#include "core/math.h"
#include "hierarchy/hierarchy.h"
#include "scene/scene.h"

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

namespace hrad {

struct ClusterNode {
  // What the descents through the tree read first, in one cache line
  Vec3 center{0.0};  // area-weighted centroid of its patches
  // Normal cone: every patch normal n has n . coneAxis >= coneCos (-1: no cone)
  Vec3 coneAxis{0.0, 0.0, 1.0};
  double coneCos = -1.0;
  uint32_t child[2] = {kInvalidId, kInvalidId};
  Vec3 areaNormal{0.0};           // sum of A n over its patches
  double area = 0.0;              // sum of its patches' areas
  double radius = 0.0;            // half the diagonal of `bounds`
  Bounds3 bounds;                 // of its patches' vertices
  uint32_t first = 0, count = 0;  // its patches: ClusterTree::patches()
  uint32_t parent = kInvalidId;
  bool isLeaf() const { return child[0] == kInvalidId; }
  // Its patches share one normal (to rounding): the cone's axis
  bool oneNormal() const { return coneCos >= 1.0 - 1e-9; }
};

class ClusterTree {
 public:
  // Links nodes this much further apart than their radii, at most (radius sum / distance)
  static constexpr double kFarField = 0.3;
  // A source group at most this fraction of a receiving patch's radius is in its far field when
  // its own radius is within kFarField of the distance between their centers (the receiver's
  // size left out: a floor beside the facets of a sofa; ClusterLinks::acceptable)
  static constexpr double kSmallSource = 0.5;
  // and holds at most this many patches (its form factor is found patch by patch)
  static constexpr uint32_t kSmallSourcePatches = 256;

  ClusterTree() = default;
  // Median splits along the longest axis of the patches' centroids, down to single patches.
  // Depends only on the scene, so a loaded solution rebuilds the same tree.
  ClusterTree(const Scene &scene, const Hierarchy &h);

  // Every node: the spatial tree's, then the class nodes (below)
  size_t size() const { return nodes_.size(); }
  // The nodes of the spatial tree, ids [0, spatialSize()): links join these alone
  size_t spatialSize() const { return spatial_; }
  const ClusterNode &operator[](uint32_t id) const { return nodes_[id]; }
  static constexpr uint32_t root() { return 0; }
  // The single-patch node of a patch.
  uint32_t leafOf(uint32_t patch) const { return leafOf_[patch]; }
  std::span<const uint32_t> patches(uint32_t node) const {
    const std::vector<uint32_t> &order = node < spatial_ ? order_ : classOrder_;
    return {order.data() + nodes_[node].first, nodes_[node].count};
  }
  // Normal classes. The spatial tree splits by position alone, and a node of a real model
  // (blocks, furniture, a room's walls) holds patches facing several ways: its normal cone
  // straddles most directions, and a descent that needs pieces whose patches face one way
  // (forEachSourcePiece, closedFormSum) went nearly down to single patches, a cost that grew
  // with the source's size. Patches are grouped by their normal (the same to kClassTolerance
  // per component), and a node of at most kMaxClasses classes has, per class, a node holding
  // its patches of that class: a spatial node if one of its children holds them all, else a
  // class node, whose children are the class's nodes of the two children. A descent splits
  // such a node into its classes at once. Class nodes have ids from spatialSize() on, no
  // parent, and their own patch lists; nodes of one class, and those of more than kMaxClasses,
  // have none.
  static constexpr int kMaxClasses = 8;
  static constexpr double kClassTolerance = 1e-4;
  std::span<const uint32_t> classes(uint32_t node) const {
    if (node >= spatial_) return {};
    return {classList_.data() + classBegin_[node], classBegin_[node + 1] - classBegin_[node]};
  }
  // The normal class of a patch, and of a node of one class (kInvalidId: several)
  uint32_t classOf(uint32_t patch) const { return classOf_[patch]; }
  uint32_t nodeClass(uint32_t node) const { return nodeClass_[node]; }
  // Whether a node holds a patch
  bool contains(uint32_t node, uint32_t patch) const;
  // Every node with its children before it (the spatial tree's from the last up, then the
  // class nodes as made), for sums from the patches up; reversed, parents come first
  const std::vector<uint32_t> &bottomUp() const { return bottomUp_; }
  // What the nodes and their arrays take
  size_t memoryBytes() const;
  // Per node, its index among the nodes of one normal (oneNormal()) or among the others, for
  // arrays that keep a different record for each kind; how many are of one normal
  uint32_t slot(uint32_t node) const { return slot_[node]; }
  size_t oneNormalCount() const { return oneNormalCount_; }
  // Distance between the boxes of two nodes (0 if they overlap).
  double boxDistance(uint32_t a, uint32_t b) const;
  // Second moment of a node's patches' area about its center: the integral of
  // (y - c)(y - c)^T
  const glm::dmat3 &secondMoment(uint32_t node) const { return second_[node]; }
  // First moment of a node's patches' area normals about its center, sum A_s n_s (y_s - c)^T
  // with y_s the patch centroids (zero for patches of one normal)
  const glm::dmat3 &firstMoment(uint32_t node) const { return first_[node]; }
  // How far from its center a node's points may lie: its radius plus the distance from its
  // center to its box's center
  double reach(uint32_t node) const { return reach_[node]; }

 private:
  // Each patch's second moment of area about its centroid, and that centroid
  struct PatchMoments {
    std::vector<glm::dmat3> second;
    std::vector<Vec3> centroid;
  };
  uint32_t build(const Scene &scene, const Hierarchy &h, const PatchMoments &moments,
                 uint32_t first, uint32_t count, uint32_t parent);
  void buildClasses(const Scene &scene);
  // A class node over nodes a and b (of one class), from their sums
  uint32_t joinClass(uint32_t a, uint32_t b, uint32_t cls);
  std::vector<ClusterNode> nodes_;
  size_t spatial_ = 0;
  std::vector<uint32_t> order_;                   // patches, grouped by spatial node
  std::vector<uint32_t> classOrder_;              // patches, grouped by class node
  std::vector<uint32_t> classBegin_, classList_;  // per spatial node + 1, its class nodes
  std::vector<uint32_t> classOf_;                 // per patch
  std::vector<uint32_t> nodeClass_;               // per node
  std::vector<uint32_t> position_;                // per patch, its index in order_
  std::vector<uint32_t> anchor_;  // per node, the spatial node whose class it holds (itself)
  std::vector<uint32_t> bottomUp_;
  std::vector<uint32_t> slot_;
  size_t oneNormalCount_ = 0;
  std::vector<uint32_t> leafOf_;    // patch -> node
  std::vector<glm::dmat3> second_;  // per node, secondMoment()
  std::vector<glm::dmat3> first_;   // per node, firstMoment()
  std::vector<double> reach_;       // per node, reach(); apart, as the descents read it alone
};

struct ClusterLink {
  uint32_t receiver, source;  // cluster nodes, the receiver a single patch
  // Visible fractions in [0, 1]: of the light sent (samples drawn by f B_s), for the transfer,
  // and of the form factor (drawn by f), for the receiver's form-factor sum (-1: not estimated
  // yet)
  float visibility = 1.0f, geometricVisibility = -1.0f;
  // The closed-form form factor from the receiver (its 2x2 quadrature points, as element links)
  // to the source's patches over the sum of their far-field factors f_s: the far-field factors
  // share the light out among the source's patches, the closed form sets the amount (1 until
  // estimated)
  float scale = 1.0f;
  // The source radiosities `visibility` was drawn by: a generation of the solver's history of
  // them, kWeightsGeometric (drawn by f alone: the source's radiosity was uniform), or
  // kWeightsUnknown (to be estimated)
  static constexpr uint8_t kWeightsGeometric = 254, kWeightsUnknown = 255;
  uint8_t weights = kWeightsUnknown;
  // What multiplies f_s in the transfer, and in the form-factor sum
  double factor() const { return double(visibility) * double(scale); }
  double geometricFactor() const { return double(geometricVisibility) * double(scale); }
};

// Where the patch normals of a node point relative to a unit direction u, from its normal cone:
// the angle a between u and the cone's axis against the cone's half-angle t, every normal faces
// away from u when a - t > 90 degrees, every one faces u when t < 90 and a + t < 90.
enum class ConeSide { Away, Facing, Mixed };
inline ConeSide coneSide(const ClusterNode &node, const Vec3 &u) {
  const double ca = glm::dot(node.coneAxis, u), sa = std::sqrt(std::max(0.0, 1.0 - ca * ca));
  const double ct = node.coneCos, st = std::sqrt(std::max(0.0, 1.0 - ct * ct));
  if (ca < ct && ca * ct + sa * st < 0.0) return ConeSide::Away;
  if (ct > 0.0 && ca * ct - sa * st > 0.0) return ConeSide::Facing;
  return ConeSide::Mixed;
}

// The far field of a piece q seen from a receiving point x of normal n_r, to first order about
// the piece's center c: a patch s at y_s = c + delta sends toward x the fraction
//   f_s = A_s n_s . g(y_s),  g(y) = (x - y) (-n_r . (x - y)) / (pi |x - y|^4),
// taken as A_s n_s . (g(c) + J delta) with J the derivative of g at c. Relative to the value
// at the center, the first-order term of a patch is
//   -(n_s . delta) / (d n_s . u) - (-n_r . delta) / (d cos_r) + 4 (u . delta) / d,
// and its second part is as large as the value where a piece is seen at a grazing angle (a
// wall at the far end of a corridor seen from its floor, whose bright upper half the center
// alone weighs like its dim lower half: 6% off in the light's mean, 3e-4 to first order,
// tests/test_cluster.cpp).
struct PieceKernel {
  Vec3 u;       // unit direction from c to x, d = |x - c|
  double k;     // -n_r . u / (pi d^2): g(c) = k u
  double cosr;  // -n_r . u
  Vec3 b;       // -n_r - 4 cosr u
  double g;     // 1 / (pi d^3)
  double e;     // 1 / (pi d^2)
  // J delta = -g (cosr delta + u (-n_r . delta) - 4 cosr u (u . delta)), so n . J delta is
  // -g (cosr n . delta + (n . u)(b . delta)).
  // f_s of a patch of area A, normal n, at delta from the piece's center
  double patch(double A, const Vec3 &n, const Vec3 &delta) const {
    const double nu = glm::dot(n, u);
    return A * (k * nu - g * (cosr * glm::dot(n, delta) + nu * glm::dot(b, delta)));
  }
  // The sum of w_s f_s over the piece's patches from its moments m = sum w_s A_s n_s and
  // N = sum w_s A_s n_s delta_s^T
  double sum(const Vec3 &m, const glm::dmat3 &N) const {
    const double tr = N[0][0] + N[1][1] + N[2][2];
    return k * glm::dot(u, m) - g * (cosr * tr + glm::dot(glm::transpose(N) * u, b));
  }
  // For patches of one normal n, N = n D^T with D = sum w_s A_s delta_s, and the sum is
  // k u . m - flatWeight(n) . D
  Vec3 flatWeight(const Vec3 &n) const { return g * (cosr * n + glm::dot(n, u) * b); }
  // sum(m, N) = k u . m + tr(L^T N) with L = gradient(): a patch at delta gets
  // A n . (k u + L delta)
  glm::dmat3 gradient() const { return -g * (cosr * glm::dmat3(1.0) + glm::outerProduct(u, b)); }
  // The same piece seen from the same point by a receiver of another normal n
  PieceKernel withNormal(const Vec3 &n) const {
    const double c = -glm::dot(n, u);
    return PieceKernel{u, c * e, c, -n - 4.0 * c * u, g, e};
  }
  // k, cosr and b are linear in the receiver's normal n_r, and so is everything a piece sends:
  // sum(m, N) = n_r . normalWeight(m, N) for the kernel of any normal at this point, so that a
  // group of receivers facing the piece gathers one vector and each member takes its normal's
  // share (ClusterLinks::gather)
  Vec3 normalWeight(const Vec3 &m, const glm::dmat3 &N) const {
    const double tr = N[0][0] + N[1][1] + N[2][2];
    const Vec3 Ntu = glm::transpose(N) * u;
    return -e * glm::dot(u, m) * u + g * ((tr - 4.0 * glm::dot(u, Ntu)) * u + Ntu);
  }
  // normalWeight for patches of one normal n: m = n S, N = n D^T
  Vec3 flatNormalWeight(const Vec3 &n, double S, const Vec3 &D) const {
    const double nu = glm::dot(n, u);
    return -e * nu * S * u + g * ((glm::dot(n, D) - 4.0 * nu * glm::dot(u, D)) * u + nu * D);
  }
};

// The kernel of a piece of center c seen from the point x, for what does not depend on the
// receiver's normal (u, e, g: normalWeight, flatNormalWeight; withNormal() gives the rest)
inline PieceKernel pointKernel(const Vec3 &x, const Vec3 &c) {
  const Vec3 d = x - c;
  const double rd = 1.0 / glm::length(d);
  PieceKernel K{d * rd, 0.0, 0.0, Vec3(0.0), 0.0, rd * rd * (1.0 / kPi)};
  K.g = K.e * rd;
  return K;
}

// normalWeight(m, N) of the piece of center c seen from x, and its derivative in x (J: column j
// the derivative along axis j), for a group of receivers to first order in the receiving point.
// With u = (x - c) / d, e = 1 / (pi d^2), g = 1 / (pi d^3), P = (I - u u^T) / d = du/dx:
//   W = -e (u . m) u + g (a u + N^T u),  a = tr N - 4 u . N^T u,
//   de/dx = -2 e u / d,  dg/dx = -3 g u / d,  d(u . m)/dx = (P m)^T,  d(N^T u)/dx = N^T P,
//   da/dx = -4 (P (N + N^T) u)^T.
inline Vec3 normalWeightAndDerivative(const Vec3 &x, const Vec3 &c, const Vec3 &m,
                                      const glm::dmat3 &N, glm::dmat3 &J) {
  const Vec3 dv = x - c;
  const double d = glm::length(dv), rd = 1.0 / d;
  const Vec3 u = dv * rd;
  const double e = rd * rd * (1.0 / kPi), g = e * rd;
  const glm::dmat3 P = (glm::dmat3(1.0) - glm::outerProduct(u, u)) * rd;
  const glm::dmat3 Nt = glm::transpose(N);
  const Vec3 Ntu = Nt * u;
  const double um = glm::dot(u, m);
  const double a = N[0][0] + N[1][1] + N[2][2] - 4.0 * glm::dot(u, Ntu);
  const Vec3 W2 = a * u + Ntu;
  J = -(glm::outerProduct(um * u, -2.0 * e * rd * u) + e * glm::outerProduct(u, P * m) +
        (e * um) * P) +
      glm::outerProduct(W2, -3.0 * g * rd * u) +
      g * (glm::outerProduct(u, -4.0 * (P * ((N + Nt) * u))) + a * P + Nt * P);
  return -e * um * u + g * W2;
}

// What forEachSourcePiece does with node q seen from (c_r, n_r): nothing of it faces c_r
// (Skip), a piece (K set), or its children instead (Split). A node is split where its normal
// cone straddles the direction to c_r, or where its box reaches behind the receiver's plane
// (the receiver's cosine is linear in the position only in front of it: the first-order term
// is then exact in it).
enum class PieceStep { Skip, Piece, Split };
inline PieceStep pieceStep(const ClusterTree &tree, uint32_t q, const Vec3 &cr, const Vec3 &nr,
                           PieceKernel &K) {
  const ClusterNode &Q = tree[q];
  const Vec3 d = cr - Q.center;
  const double d2 = glm::dot(d, d);
  if (!(d2 > 0.0)) return PieceStep::Skip;
  const double dist = std::sqrt(d2), rdist = 1.0 / dist;
  const Vec3 u = d * rdist;
  const double cosr = -glm::dot(nr, u);
  if (!(cosr > 0.0)) return PieceStep::Skip;
  if (Q.isLeaf()) {
    if (!(glm::dot(Q.coneAxis, u) > 0.0)) return PieceStep::Skip;
  } else {
    const ConeSide side = coneSide(Q, u);
    if (side == ConeSide::Away) return PieceStep::Skip;
    if (side == ConeSide::Mixed) return PieceStep::Split;
    // A node whose points may reach the receiver's plane (|delta| >= d cos_r), as a wall
    // standing on a floor does, is split if its box reaches behind that plane
    const double reach = tree.reach(q);
    if (!(reach < dist * cosr)) {
      const double front = glm::dot(nr, Q.bounds.center() - cr) - Q.bounds.halfWidth(nr);
      if (front < -1e-9 * reach) return PieceStep::Split;
    }
  }
  const double rd2 = rdist * rdist;
  K = PieceKernel{u,
                  cosr * rd2 * (1.0 / kPi),
                  cosr,
                  -nr - 4.0 * cosr * u,
                  rd2 * rdist * (1.0 / kPi),
                  rd2 * (1.0 / kPi)};
  return PieceStep::Piece;
}

// Pushes what a descent splits node q into: its classes if it has them, else its children
// (each asked for from memory). Returns the new top; stack holds kSplitStack entries.
inline constexpr int kSplitStack = 256;
inline int pushSplit(const ClusterTree &tree, uint32_t q, uint32_t *stack, int top) {
  const std::span<const uint32_t> classes = tree.classes(q);
  HRAD_CHECK(top + int(std::max<size_t>(classes.size(), 2)) <= kSplitStack);
  const int from = top;
  if (!classes.empty()) {
    for (size_t i = classes.size(); i-- > 0;) stack[top++] = classes[i];
  } else {
    stack[top++] = tree[q].child[1], stack[top++] = tree[q].child[0];
  }
  // The nodes below a large model's top levels are cache misses: asked for now, they arrive
  // while their siblings are handled
  for (int i = from; i < top; ++i) __builtin_prefetch(&tree[stack[i]]);
  return top;
}

// The pieces of a source node seen from a receiving point c_r of normal n_r: calls
// piece(q, K) for nodes q that together hold every patch of the source that can face c_r,
// with K the piece's kernel (PieceKernel: u the unit direction from q's center to c_r); every
// patch s of q faces u (n_s . u > 0). A patch s of a piece gets the far-field factor
// max(0, K.patch(A_s, n_s, y_s - c_q)). The pieces start as the source's descendants two
// levels down (a kernel evaluated at one center underestimates the mean of 1/d^2 over the
// source by about (radius / d)^2, and pieces of half the radius cut that by four), split
// further by pieceStep, so that a whole piece's light toward c_r is
// K.sum(sum A_s B_s n_s, sum A_s B_s n_s delta_s^T): a link costs a few pieces per gather, not
// one term per patch.
template <class Fn>
void forEachSourcePiece(const ClusterTree &tree, uint32_t source, const Vec3 &cr, const Vec3 &nr,
                        Fn &&piece) {
  // Depth first: at most twice the tree's depth plus kMaxClasses entries (a median-split tree
  // over 2^32 patches is 33 levels deep)
  uint32_t stack[kSplitStack];
  int top = 0;
  const ClusterNode &S = tree[source];
  if (S.isLeaf()) {
    stack[top++] = source;
  } else {
    for (uint32_t c : S.child) {
      const ClusterNode &C = tree[c];
      if (C.isLeaf())
        stack[top++] = c;
      else
        stack[top++] = C.child[1], stack[top++] = C.child[0];
    }
  }
  PieceKernel K;
  while (top > 0) {
    const uint32_t q = stack[--top];
    switch (pieceStep(tree, q, cr, nr, K)) {
      case PieceStep::Skip:
        break;
      case PieceStep::Piece:
        piece(q, K);
        break;
      case PieceStep::Split:
        top = pushSplit(tree, q, stack, top);
    }
  }
}

// The far-field factor f_s of every patch s of the source seen from (c_r, n_r), through
// forEachSourcePiece: calls fn(s, f_s) for the patches with f_s > 0.
template <class Fn>
void forEachSourcePatch(const ClusterTree &tree, const Scene &scene, uint32_t sourceNode,
                        const Vec3 &cr, const Vec3 &nr, Fn &&fn) {
  forEachSourcePiece(tree, sourceNode, cr, nr, [&](uint32_t q, const PieceKernel &K) {
    const Vec3 &c = tree[q].center;
    for (uint32_t s : tree.patches(q)) {
      const Patch &P = scene.patches[s];
      const double f = K.patch(P.area, P.normal, tree[tree.leafOf(s)].center - c);
      if (f > 0.0) fn(s, f);
    }
  });
}

// The piece of forEachSourcePiece that holds patch s of the source node, with its kernel K
// (kInvalidId if the descent skips s), found by following the pieces' descent along the path to
// s alone: what a shooting patch sends along a cluster link, without listing the link's other
// patches.
inline uint32_t sourcePatchPiece(const ClusterTree &tree, uint32_t source, uint32_t s,
                                 const Vec3 &cr, const Vec3 &nr, PieceKernel &K) {
  if (!tree.contains(source, s)) return kInvalidId;
  // Where forEachSourcePiece starts: the source if a leaf, else its children, non-leaf children
  // replaced by theirs; then down the splits that hold s
  auto holding = [&](uint32_t q) {
    const ClusterNode &Q = tree[q];
    return tree.contains(Q.child[0], s) ? Q.child[0] : Q.child[1];
  };
  uint32_t q = source;
  if (!tree[q].isLeaf()) {
    q = holding(q);
    if (!tree[q].isLeaf()) q = holding(q);
  }
  for (int depth = 0; depth < kSplitStack; ++depth) {
    const PieceStep step = pieceStep(tree, q, cr, nr, K);
    if (step == PieceStep::Skip) return kInvalidId;
    if (step == PieceStep::Piece) return q;
    const std::span<const uint32_t> classes = tree.classes(q);
    if (classes.empty()) {
      q = holding(q);
    } else {
      const auto it = std::find_if(classes.begin(), classes.end(), [&](uint32_t c) {
        return tree.nodeClass(c) == tree.classOf(s);
      });
      if (it == classes.end()) return kInvalidId;
      q = *it;
    }
  }
  return kInvalidId;
}

// The far-field factor f_s that forEachSourcePatch gives one patch s of the source node (0 if
// it gives it none), through sourcePatchPiece.
inline double sourcePatchFactor(const ClusterTree &tree, const Scene &scene, uint32_t source,
                                uint32_t s, const Vec3 &cr, const Vec3 &nr) {
  PieceKernel K;
  const uint32_t q = sourcePatchPiece(tree, source, s, cr, nr, K);
  if (q == kInvalidId) return 0.0;
  const Patch &P = scene.patches[s];
  const double f = K.patch(P.area, P.normal, tree[tree.leafOf(s)].center - tree[q].center);
  return f > 0.0 ? f : 0.0;
}

// The sum of the far-field factors f_s of a piece's patches (K.sum of its area moments; the
// first moment vanishes for patches of one normal)
inline double pieceFormFactor(const ClusterTree &tree, uint32_t q, const PieceKernel &K) {
  const ClusterNode &Q = tree[q];
  const double f =
      Q.oneNormal() ? K.k * glm::dot(Q.areaNormal, K.u) : K.sum(Q.areaNormal, tree.firstMoment(q));
  return std::max(0.0, f);
}

// pieceFormFactor as a linear function of the receiver's normal (PieceKernel::normalWeight),
// unclamped: what a group of receivers sums
inline Vec3 pieceFormFactorWeight(const ClusterTree &tree, uint32_t q, const PieceKernel &K) {
  const ClusterNode &Q = tree[q];
  return Q.oneNormal() ? K.flatNormalWeight(Q.coneAxis, Q.area, Vec3(0.0))
                       : K.normalWeight(Q.areaNormal, tree.firstMoment(q));
}

// Sum of the far-field factors f_s of forEachSourcePatch over the whole source, from its
// pieces alone
inline double farFieldSum(const ClusterTree &tree, uint32_t source, const Vec3 &cr,
                          const Vec3 &nr) {
  double f = 0.0;
  forEachSourcePiece(tree, source, cr, nr,
                     [&](uint32_t q, const PieceKernel &K) { f += pieceFormFactor(tree, q, K); });
  return f;
}

// One step of drawPatch at node q (not a leaf): the child c taken with probability weight(c) /
// (weight(c0) + weight(c1)), v rescaled to it (a node whose children both weigh nothing takes
// the first)
template <class Weight>
void drawStep(const ClusterTree &tree, uint32_t &q, double &v, Weight &&weight) {
  const uint32_t c0 = tree[q].child[0], c1 = tree[q].child[1];
  const double w0 = std::max(0.0, weight(c0)), w1 = std::max(0.0, weight(c1));
  const double p0 = w0 + w1 > 0.0 ? w0 / (w0 + w1) : 1.0;
  if (v < p0 || !(w1 > 0.0)) {
    q = c0, v = p0 > 0.0 ? std::min(v / p0, 1.0 - 0x1.0p-53) : 0.0;
  } else {
    q = c1, v = std::min((v - p0) / (1.0 - p0), 1.0 - 0x1.0p-53);
  }
}

// A patch of node q drawn by descending the tree from q (drawStep at each node), with v in
// [0, 1) the uniform variable.
template <class Weight>
uint32_t drawPatch(const ClusterTree &tree, uint32_t q, double v, Weight &&weight) {
  while (!tree[q].isLeaf()) drawStep(tree, q, v, weight);
  return tree.patches(q)[0];
}

// n draws of drawPatch at once, draw k from node q[k] with v[k] and the weights weight(k, c),
// into out[k]: the descents go down in lockstep, so that their loads of tree nodes (a large
// model's tree is far larger than the caches) are in flight together instead of one after
// another. The same patches as n calls of drawPatch; q and v are consumed.
template <class Weight>
void drawPatches(const ClusterTree &tree, int n, uint32_t *q, double *v, Weight &&weight,
                 uint32_t *out) {
  for (bool moved = true; moved;) {
    moved = false;
    for (int k = 0; k < n; ++k) {
      if (tree[q[k]].isLeaf()) continue;
      drawStep(tree, q[k], v[k], [&](uint32_t c) { return weight(k, c); });
      moved = true;
    }
  }
  for (int k = 0; k < n; ++k) out[k] = tree.patches(q[k])[0];
}

// Sum over the source's patches of the closed-form form factor from the point x (normal nr) to
// each patch in front of which x lies (pointToPolygon), with the far-field kernel standing in
// for nodes and patches whose radius is at most a small ratio of their distance to x and whose
// patches all face x: the cost follows how close the source is, not how many patches it holds.
// A node whose patches share one normal, wholly in front of x with x in front of it, takes the
// kernel's expansion to second order (quadrupoleFactor) up to kFarFieldQuadrupole. Otherwise the
// far field of a node is exact to first order only when its patches share one normal (the
// weights A_s n_s . u then centre on the area centroid): the ratio is kFarFieldExactFlat for a
// patch or a group of coplanar ones (error about the ratio squared), kFarFieldExact otherwise
// (error about linear in it: 1.3% at 0.04). Within 5e-4 of the patch-by-patch closed forms
// (tested). Skipped whole, as they give nothing: nodes wholly behind x's plane, and nodes of one
// normal with x behind all their patches or facing the way x's plane faces.
double closedFormSum(const ClusterTree &tree, const Scene &scene, uint32_t source, const Vec3 &x,
                     const Vec3 &nr);
// closedFormSum at each of up to kMaxClosedFormPoints points of one receiver (normal nr) into
// out[i], in one descent of the tree: the same sums, at the cost of the nodes the points need,
// not of one descent each
inline constexpr size_t kMaxClosedFormPoints = 8;
void closedFormSums(const ClusterTree &tree, const Scene &scene, uint32_t source,
                    std::span<const Vec3> xs, const Vec3 &nr, double *out);
inline constexpr double kFarFieldExact = 0.01, kFarFieldExactFlat = 0.03;
// Where a node of one normal lies wholly in front of x and x in front of its patches, the
// kernel is smooth over it and its expansion to second order about the node's center, through
// the node's second moment of area, stands in for its patches up to this ratio of radius to
// distance (error about the ratio cubed, or to the fourth for shapes symmetric about their
// centre: 1e-4 and below at 0.1).
inline constexpr double kFarFieldQuadrupole = 0.1;

// The integral over a planar source of normal ns, area A, area centroid c and second moment M
// about c of the point-to-area kernel from x (normal nr),
//   (nr . (y - x)) (ns . (x - y)) / (pi |y - x|^4),
// from its Taylor expansion to second order about c (the first-order term vanishes about the
// centroid). Valid where the source lies in front of x and x in front of the source.
double quadrupoleFactor(const Vec3 &x, const Vec3 &nr, const Vec3 &c, double A, const Vec3 &ns,
                        const glm::dmat3 &M);

// Second moment of area of a planar polygon (in the patch's frame, CCW) about its area centroid,
// in 3D; also returns the centroid (3D) and the area.
glm::dmat3 polygonSecondMoment(const Patch &P, Vec3 &centroid, double &area);

}  // namespace hrad
