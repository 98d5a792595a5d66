#include "radiosity/exact.h"

#include "core/error.h"
#include "core/stats.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>

#include <cmath>
#include <cstdio>

namespace hrad {

namespace {

// Leaves in depth-first order, so the leaves below any element form one contiguous range.
struct LeafOrder {
  std::vector<uint32_t> leaves;
  std::vector<uint32_t> first, count;  // per element: its range in `leaves`
};

void orderLeaves(const Hierarchy &h, uint32_t id, LeafOrder &o) {
  o.first[id] = uint32_t(o.leaves.size());
  const Element &e = h[id];
  if (e.isLeaf())
    o.leaves.push_back(id);
  else
    for (uint32_t c = e.firstChild; c < e.firstChild + e.childCount; ++c) orderLeaves(h, c, o);
  o.count[id] = uint32_t(o.leaves.size()) - o.first[id];
}

LeafOrder leafOrder(const Hierarchy &h) {
  LeafOrder o;
  o.first.assign(h.size(), 0);
  o.count.assign(h.size(), 0);
  for (uint32_t p = 0; p < h.patchCount(); ++p) orderLeaves(h, p, o);
  return o;
}

std::string humanBytes(size_t bytes) {
  char buf[64];
  double b = double(bytes);
  if (b >= double(1ull << 30))
    std::snprintf(buf, sizeof buf, "%.1f GiB", b / double(1ull << 30));
  else
    std::snprintf(buf, sizeof buf, "%.1f MiB", b / double(1ull << 20));
  return buf;
}

// The element links and the cluster links as links between root patches.
std::vector<Link> allLinks(const Solver &s) {
  std::vector<Link> links = s.links();
  const std::vector<Link> expanded = s.expandClusterLinks();
  links.insert(links.end(), expanded.begin(), expanded.end());
  return links;
}

// y = M x on leaf vectors (in leaf order), through the links: area averages up, gather, push down.
Eigen::VectorXd applyM(const Solver &s, const std::vector<Link> &links, const LeafOrder &o,
                       const std::vector<double> &g, const std::vector<double> &sent,
                       const Eigen::VectorXd &x) {
  const Hierarchy &h = s.hierarchy();
  std::vector<double> avg(h.size(), 0.0), H(h.size(), 0.0);
  std::vector<Vec2> G(h.size(), Vec2(0.0));  // gradient of each element's gathered irradiance
  for (uint32_t id = 0; id < h.size(); ++id) {
    double acc = 0.0;
    for (uint32_t k = o.first[id]; k < o.first[id] + o.count[id]; ++k)
      acc += h[o.leaves[k]].area * (sent[k] * x[k]);
    avg[id] = acc / h[id].area;
  }
  std::vector<Moment<double>> moment;
  firstMoments(h, avg, moment);
  for (const Link &l : links) {
    const double carried = double(l.F) * l.sourceValue(avg[l.source], moment[l.source]);
    H[l.receiver] += carried;
    G[l.receiver] += carried * Vec2(l.slopeX, l.slopeY);
  }
  Eigen::VectorXd y(o.leaves.size());
  for (size_t k = 0; k < o.leaves.size(); ++k) {
    double sum = 0.0;
    const uint32_t leaf = o.leaves[k];
    for (uint32_t a = leaf; a != kInvalidId; a = h[a].parent)
      sum += H[a] + glm::dot(G[a], h.centroidOffset(a, leaf));
    y[Eigen::Index(k)] = g[k] * sum;
  }
  return y;
}

}  // namespace

ExactStats ExactSolver::estimate(const Solver &s, const ExactOptions &o) {
  const Hierarchy &h = s.hierarchy();
  ExactStats st;
  st.leaves = h.leafCount();
  st.dense = st.leaves <= o.denseMaxLeaves;
  if (st.dense) {
    st.entries = st.leaves * st.leaves;
    st.bytes = st.entries * sizeof(double) + st.leaves * 64;
  } else {
    LeafOrder order = leafOrder(h);
    size_t entries = st.leaves;
    // The cluster links as patch links, without copying the element links beside them
    auto count = [&](const Link &l) {
      entries += size_t(order.count[l.receiver]) * size_t(order.count[l.source]);
    };
    for (const Link &l : s.links()) count(l);
    for (const Link &l : s.expandClusterLinks()) count(l);
    st.entries = entries;
    // Triplets while assembling, then M and one channel's matrix in compressed form
    st.bytes = entries * (16 + 12 + 12) + st.leaves * 128;
  }
  return st;
}

namespace {
// A link's share at each leaf below its receiver (Link::factorAt), and the weight of each leaf
// below its source (Link::sourceWeightAt)
struct LinkShares {
  std::vector<double> share, weight;
  void of(const Hierarchy &h, const LeafOrder &order, const Link &l) {
    const uint32_t r0 = order.first[l.receiver], nr = order.count[l.receiver];
    share.resize(nr);
    for (uint32_t i = 0; i < nr; ++i)
      share[i] = l.factorAt(h.centroidOffset(l.receiver, order.leaves[r0 + i]));
    const uint32_t s0 = order.first[l.source], ns = order.count[l.source];
    weight.resize(ns);
    for (uint32_t j = 0; j < ns; ++j)
      weight[j] = l.sourceWeightAt(h.centroidOffset(l.source, order.leaves[s0 + j]));
  }
};

// The system's parts, in leaf order
struct LeafSystem {
  const Solver &s;
  const Hierarchy &h;
  std::vector<Link> links;
  LeafOrder order;
  std::vector<double> g, sent;  // gather and send scales
  Eigen::Index L;

  explicit LeafSystem(const Solver &solver)
      : s(solver), h(solver.hierarchy()), links(allLinks(solver)), order(leafOrder(h)) {
    L = Eigen::Index(order.leaves.size());
    g.resize(order.leaves.size()), sent.resize(order.leaves.size());
    for (size_t k = 0; k < order.leaves.size(); ++k) {
      g[k] = s.gatherScale(order.leaves[k]);
      sent[k] = s.sendScale(order.leaves[k]);
    }
  }
  double rho(Eigen::Index k, int c) const {
    const uint32_t leaf = order.leaves[size_t(k)];
    return s.state().reflectanceOf(leaf, h[leaf].patch)[c];
  }
  // The right-hand side: the emission, plus the reflected direct light of luminaires, sun and
  // sky (not scaled by the gather scale, as the gather adds it)
  double b(Eigen::Index k, int c) const {
    const uint32_t leaf = order.leaves[size_t(k)];
    const double E = s.state().emission[h[leaf].patch][c];
    return direct ? E + rho(k, c) * s.state().Hdirect[leaf][c] : E;
  }
  bool direct = !s.directLight().empty();
};

// Dense LU of A = I - diag(rho g) M per channel, assembled column by column of each link's
// source leaves
void solveDense(const LeafSystem &sys, Eigen::MatrixXd &X) {
  const Hierarchy &h = sys.h;
  const LeafOrder &order = sys.order;
  const Eigen::Index L = sys.L;
  LinkShares sh;
  Eigen::MatrixXd A(L, L);
  Eigen::VectorXd coef(L), b(L);
  for (int c = 0; c < 3; ++c) {
    for (Eigen::Index k = 0; k < L; ++k) {
      coef[k] = sys.rho(k, c) * sys.g[size_t(k)];
      b[k] = sys.b(k, c);
    }
    A.setIdentity();
    for (const Link &l : sys.links) {
      const Eigen::Index r0 = order.first[l.receiver], nr = order.count[l.receiver];
      const uint32_t s0 = order.first[l.source], ns = order.count[l.source];
      const double Fs = double(l.F) / h[l.source].area;
      sh.of(h, order, l);
      const Eigen::VectorXd col =
          coef.segment(r0, nr).cwiseProduct(Eigen::Map<const Eigen::VectorXd>(sh.share.data(), nr));
      for (uint32_t j = s0; j < s0 + ns; ++j)
        A.col(j).segment(r0, nr) -=
            (Fs * sh.weight[j - s0] * (sys.sent[j] * h[order.leaves[j]].area)) * col;
    }
    Eigen::PartialPivLU<Eigen::Ref<Eigen::MatrixXd>> lu(A);
    X.col(c) = lu.solve(b);
  }
}

// M once (channel-independent), then BiCGSTAB on I - diag(rho) M per channel, from the
// solver's radiosities
void solveSparse(const LeafSystem &sys, const ExactOptions &o, Eigen::MatrixXd &X, ExactStats &st) {
  const Hierarchy &h = sys.h;
  const LeafOrder &order = sys.order;
  const Eigen::Index L = sys.L;
  using SparseMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  SparseMatrix M(L, L);
  {
    LinkShares sh;
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(st.entries);
    for (const Link &l : sys.links) {
      const uint32_t r0 = order.first[l.receiver], nr = order.count[l.receiver];
      const uint32_t s0 = order.first[l.source], ns = order.count[l.source];
      const double Fs = double(l.F) / h[l.source].area;
      sh.of(h, order, l);
      for (uint32_t i = r0; i < r0 + nr; ++i)
        for (uint32_t j = s0; j < s0 + ns; ++j)
          triplets.emplace_back(int(i), int(j),
                                sys.g[i] * sh.share[i - r0] * Fs * sh.weight[j - s0] *
                                    (sys.sent[j] * h[order.leaves[j]].area));
    }
    M.setFromTriplets(triplets.begin(), triplets.end());
  }
  st.entries = size_t(M.nonZeros());
  SparseMatrix I(L, L);
  I.setIdentity();
  Eigen::VectorXd rho(L), b(L), guess(L);
  for (int c = 0; c < 3; ++c) {
    for (Eigen::Index k = 0; k < L; ++k) {
      rho[k] = sys.rho(k, c);
      b[k] = sys.b(k, c);
      guess[k] = sys.s.state().B[order.leaves[size_t(k)]][c];
    }
    SparseMatrix A = I - SparseMatrix(rho.asDiagonal() * M);
    Eigen::BiCGSTAB<SparseMatrix> bicg;
    bicg.setTolerance(o.sparseTolerance);
    bicg.setMaxIterations(10000);
    bicg.compute(A);
    X.col(c) = bicg.solveWithGuess(b, guess);
    if (bicg.info() != Eigen::Success)
      throw Error("exact solve: the sparse solver did not converge (" +
                  std::to_string(bicg.iterations()) + " iterations, relative error " +
                  std::to_string(bicg.error()) + ")");
    st.iterations = std::max(st.iterations, int(bicg.iterations()));
  }
}

// Largest relative residual against the hierarchical operator itself (a check of the assembly)
double residual(const LeafSystem &sys, const Eigen::MatrixXd &X) {
  double worst = 0.0;
  for (int c = 0; c < 3; ++c) {
    Eigen::VectorXd x = X.col(c), b(sys.L), rho(sys.L);
    for (Eigen::Index k = 0; k < sys.L; ++k) b[k] = sys.b(k, c), rho[k] = sys.rho(k, c);
    Eigen::VectorXd r =
        b - x + rho.cwiseProduct(applyM(sys.s, sys.links, sys.order, sys.g, sys.sent, x));
    double norm = b.norm();
    if (norm > 0.0) worst = std::max(worst, r.norm() / norm);
  }
  return worst;
}
}  // namespace

ExactStats ExactSolver::solve(Solver &s, const ExactOptions &o) {
  Timer timer;
  ExactStats st = estimate(s, o);
  auto need = [&]() {
    return "the system would need about " + humanBytes(st.bytes) + " (" + std::to_string(st.bytes) +
           " bytes)";
  };
  if (st.leaves > o.maxLeaves)
    throw Error("exact solve refused: " + std::to_string(st.leaves) +
                " leaves is more than the limit of " + std::to_string(o.maxLeaves) + "; " + need());
  if (st.bytes > o.maxBytes)
    throw Error("exact solve refused: " + std::to_string(st.leaves) + " leaves, " + need() +
                ", more than the limit of " + humanBytes(o.maxBytes));

  const LeafSystem sys(s);
  Eigen::MatrixXd X(sys.L, 3);  // the solution, one column per channel
  if (st.dense)
    solveDense(sys, X);
  else
    solveSparse(sys, o, X, st);
  if (!X.allFinite())
    throw s.divergenceError("the leaf system has no finite solution (its matrix is singular)");
  st.residual = residual(sys, X);

  // Irradiance and spreads from one gather with the exact radiosities, then the exact values
  const Hierarchy &h = s.hierarchy();
  auto store = [&]() {
    for (Eigen::Index k = 0; k < sys.L; ++k)
      s.state().B[sys.order.leaves[size_t(k)]] = RGB(X(k, 0), X(k, 1), X(k, 2));
    for (uint32_t p = 0; p < h.patchCount(); ++p) s.pullUp(p);
  };
  store();
  s.gatherPushPull();
  store();
  s.computeEnergy();
  SolverState &state = s.state();
  state.energy.unconverged = RGB(0.0);
  state.stats.converged = true;
  st.seconds = timer.seconds();
  state.stats.secondsSolving += st.seconds;
  state.stats.secondsTotal += st.seconds;
  return st;
}

}  // namespace hrad
