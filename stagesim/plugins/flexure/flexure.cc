// Copyright 2026 stagesim authors. Apache-2.0.
//
// stagesim.flexure: a compiled 6-DOF spring-damper element between two bodies, as a MuJoCo passive
// force plugin. It closes a kinematic loop of a flexure mechanism without a weld constraint and
// without a ghost body (README.md beside this file; docs/theory.md, "Loop-closing flexures").
//
// The element joins site1 (on body 1) and site2 (on body 2). With site positions p1, p2 and
// orientations R1, R2 (columns: site axes in world), and d0, Q0 the values of R1^T (p2 - p1) and
// R1^T R2 in the reference configuration qpos0 (normally 0 and I: the builder puts both sites at the
// flexure centre; taking them from the model makes a written and re-read MJCF file, whose numbers
// are rounded, start undeformed too),
//   d = R1^T (p2 - p1) - d0              relative translation in the site-1 frame [m]
//   theta = log(R1^T R2 Q0^T)            relative rotation vector in the site-1 frame [rad]
//   e = (d, theta),   U = 1/2 e^T K e    elastic energy [J]
// and the damping acts on e' = (d', J_l(theta)^-1 w_rel) with w_rel = R1^T (w2 - w1) the relative
// angular velocity and J_l the left Jacobian of SO(3). With g = K e + C e', the generalised force is
// exactly -dU/dq - (C e')^T de'/dq': body 2 receives the wrench (-f, -m) at p2 and body 1 the wrench
// (+f, +m) at p2, where f = R1 g_d and m = R1 J_l(theta)^-T g_theta. The force is therefore the
// gradient of U (energy is conserved without damping) and its linearisation at e = 0 is
// J^T K J with J the relative-motion Jacobian of the two sites (stagesim/linear.py).
//
// K and C are symmetric positive semidefinite 6x6 matrices in the site-1 frame, order
// (tx, ty, tz, rx, ry, rz), given as 6 numbers (diagonal), 21 (upper triangle, row by row) or 36
// (full, symmetric).
//
// An element may join N pairs of sites at once (site1 and site2 are then lists of N names): its
// deformation is the 6N vector of the pairs' e_i, its energy 1/2 e^T K e with a coupled 6N x 6N K (and
// C), and each pair receives the wrench of its own block of g = K e + C e'. That is the condensed
// stiffness of an elastic part between its attachment points (stagesim/elastic.py): N - 1 nodes
// relative to a reference node. K and C are then given as 6N (diagonal), 6N(6N+1)/2 (upper triangle)
// or (6N)^2 numbers.

#include <mujoco/mujoco.h>

#include "common/config_reader.h"

#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <new>
#include <string>
#include <vector>

namespace stagesim::flexure {
namespace {

constexpr char kPluginName[] = "stagesim.flexure";

// Configuration keys, in the order of the attribute table (README.md).
constexpr char kSite1[] = "site1";
constexpr char kSite2[] = "site2";
constexpr char kStiffness[] = "stiffness";
constexpr char kDamping[] = "damping";
constexpr char kDampingBeta[] = "damping_beta";

const char* const kAttributes[] = {kSite1, kSite2, kStiffness, kDamping, kDampingBeta};

constexpr char kUnit[] = "N/m, N/rad, N m/rad (per component)";
constexpr char kDampingUnit[] = "N s/m, N s/rad, N m s/rad (per component)";

// Everything the configuration determines; lives in d->plugin_data[instance].
// One pair of sites: body 1 carries the frame, body 2 moves relative to it.
struct Pair {
  int site1 = -1;
  int site2 = -1;
  int body1 = -1;
  int body2 = -1;
  mjtNum d0[3] = {0, 0, 0};                    // reference R1^T (p2 - p1) [m]
  mjtNum q0[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};  // reference R1^T R2, row-major
};

struct Element {
  std::vector<Pair> pairs;
  int n = 0;              // 6 * pairs.size()
  std::vector<double> K;  // n x n, row-major, each pair's site-1 frame
  std::vector<double> C;
  bool diagonal = true;  // both K and C diagonal: the cheaper product
  bool damped = false;   // C != 0
};

using plugin::ConfigReader;
using plugin::last_error;
using plugin::Warn;

// Smallest eigenvalue of a symmetric n x n matrix (cyclic Jacobi rotations; converges quadratically).
double MinEigenvalue(std::vector<double> a, int n) {
  for (int sweep = 0; sweep < 100; ++sweep) {
    double off = 0.0, diag = 0.0;
    for (int i = 0; i < n; ++i) {
      diag += a[i * n + i] * a[i * n + i];
      for (int j = i + 1; j < n; ++j) off += a[i * n + j] * a[i * n + j];
    }
    if (off <= 1e-30 * diag) break;
    for (int p = 0; p < n; ++p) {
      for (int q = p + 1; q < n; ++q) {
        const double apq = a[p * n + q];
        if (apq == 0.0) continue;
        const double theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < n; ++k) {  // columns p, q
          const double akp = a[k * n + p], akq = a[k * n + q];
          a[k * n + p] = c * akp - s * akq;
          a[k * n + q] = s * akp + c * akq;
        }
        for (int k = 0; k < n; ++k) {  // rows p, q
          const double apk = a[p * n + k], aqk = a[q * n + k];
          a[p * n + k] = c * apk - s * aqk;
          a[q * n + k] = s * apk + c * aqk;
        }
      }
    }
  }
  double lo = a[0];
  for (int i = 1; i < n; ++i) lo = std::fmin(lo, a[i * n + i]);
  return lo;
}

// Tolerance of the positive-semidefinite test on the unit-diagonal normalised matrix: its smallest
// eigenvalue may be down to -kPsdTolerance (round-off of a singular, e.g. condensed, stiffness).
constexpr double kPsdTolerance = 1e-9;

// Whether a + shift I (symmetric n x n) has a Cholesky factor, i.e. is positive definite: with a of unit
// (or zero) diagonal this is lambda_min(a) > -shift. Cholesky is backward stable (the computed factor is
// exact for a + E, |E| ~ n u |a|, far below the shift), so the test is reliable, and at n^3/3 operations
// it is some 100 times cheaper than Jacobi rotations for a condensed part's 54 x 54 matrix.
bool ShiftedCholeskySucceeds(std::vector<double> a, int n, double shift) {
  for (int i = 0; i < n; ++i) a[i * n + i] += shift;
  for (int j = 0; j < n; ++j) {
    double djj = a[j * n + j];
    for (int k = 0; k < j; ++k) djj -= a[j * n + k] * a[j * n + k];
    if (!(djj > 0.0)) return false;
    const double ljj = std::sqrt(djj);
    a[j * n + j] = ljj;
    for (int i = j + 1; i < n; ++i) {
      double s = a[i * n + j];
      for (int k = 0; k < j; ++k) s -= a[i * n + k] * a[j * n + k];
      a[i * n + j] = s / ljj;
    }
  }
  return true;
}

// Reads an n x n symmetric PSD matrix from n / n(n+1)/2 / n^2 numbers; false (after a warning) if
// invalid. An absent key gives zero when `required` is false.
bool ReadMatrix(ConfigReader& c, const char* key, const char* unit, bool required, int n,
                std::vector<double>* matrix) {
  std::vector<double>& out = *matrix;
  out.assign(static_cast<size_t>(n) * n, 0.0);
  const size_t upper = static_cast<size_t>(n) * (n + 1) / 2, full = static_cast<size_t>(n) * n;
  const std::vector<double> v = c.List(key, unit, static_cast<int>(full));
  if (!c.ok()) return false;
  char counts[128];
  std::snprintf(counts, sizeof(counts), "%d (diagonal), %zu (upper triangle) or %zu numbers", n, upper, full);
  if (v.empty()) {
    if (required) {
      char what[160];
      std::snprintf(what, sizeof(what), "is required (%s)", counts);
      c.Fail(key, "", unit, what);
    }
    return c.ok();
  }
  if (v.size() == static_cast<size_t>(n)) {
    for (int i = 0; i < n; ++i) out[i * n + i] = v[i];
  } else if (v.size() == upper) {
    size_t k = 0;
    for (int i = 0; i < n; ++i) {
      for (int j = i; j < n; ++j, ++k) out[i * n + j] = out[j * n + i] = v[k];
    }
  } else if (v.size() == full) {
    for (size_t i = 0; i < full; ++i) out[i] = v[i];
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const double a = out[i * n + j], b = out[j * n + i];
        if (std::fabs(a - b) > 1e-12 * (std::fabs(a) + std::fabs(b))) {
          char what[128];
          std::snprintf(what, sizeof(what), "is not symmetric: entry (%d,%d) = %.6g, (%d,%d) = %.6g",
                        i, j, a, j, i, b);
          c.Fail(key, "...", unit, what);
          return false;
        }
      }
    }
  } else {
    char what[200];
    std::snprintf(what, sizeof(what), "has %zu numbers; %s are required", v.size(), counts);
    c.Fail(key, "...", unit, what);
    return false;
  }
  // Positive semidefinite, tested on D^-1/2 K D^-1/2 (D its diagonal) so that the mixed units of
  // the blocks do not matter; a zero diagonal entry requires a zero row.
  std::vector<double> scale(n);
  for (int i = 0; i < n; ++i) {
    const double kii = out[i * n + i];
    if (kii < 0.0) {
      char what[96];
      std::snprintf(what, sizeof(what), "has a negative diagonal entry %d: %.6g", i, kii);
      c.Fail(key, "...", unit, what);
      return false;
    }
    scale[i] = kii > 0.0 ? 1.0 / std::sqrt(kii) : 0.0;
    if (kii == 0.0) {
      for (int j = 0; j < n; ++j) {
        if (out[i * n + j] != 0.0) {
          char what[96];
          std::snprintf(what, sizeof(what), "is not positive semidefinite (diagonal entry %d is 0, row %d is not)", i, i);
          c.Fail(key, "...", unit, what);
          return false;
        }
      }
    }
  }
  std::vector<double> normalised(static_cast<size_t>(n) * n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) normalised[i * n + j] = out[i * n + j] * scale[i] * scale[j];
  }
  if (ShiftedCholeskySucceeds(normalised, n, kPsdTolerance)) return true;
  // Not positive semidefinite: the (slower) eigenvalue only to say by how much.
  const double lo = MinEigenvalue(normalised, n);
  if (lo < -kPsdTolerance) {
    char what[128];
    std::snprintf(what, sizeof(what),
                  "is not positive semidefinite (smallest eigenvalue of the normalised matrix %.3g)", lo);
    c.Fail(key, "...", unit, what);
    return false;
  }
  return true;
}

// Site names of a key: a whitespace-separated list.
std::vector<std::string> SiteNames(ConfigReader& c, const char* key) {
  std::vector<std::string> out;
  const std::string text = c.String(key);
  size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    size_t j = i;
    while (j < text.size() && !std::isspace(static_cast<unsigned char>(text[j]))) ++j;
    if (j > i) out.push_back(text.substr(i, j - i));
    i = j;
  }
  return out;
}

int SiteId(ConfigReader& c, const mjModel* m, const char* key, const std::string& name) {
  const int id = mj_name2id(m, mjOBJ_SITE, name.c_str());
  if (id < 0) c.Fail(key, name.c_str(), "name", "is not a site of the model");
  return id;
}

// World pose of a site in the reference configuration qpos0: the site's pose in its body composed
// with body_pos / body_quat up the tree (a body's pose relative to its parent at qpos0).
void ReferencePose(const mjModel* m, int site, mjtNum pos[3], mjtNum mat[9]) {
  mjtNum quat[4];
  mju_copy3(pos, m->site_pos + 3 * site);
  mju_copy4(quat, m->site_quat + 4 * site);
  for (int b = m->site_bodyid[site]; b > 0; b = m->body_parentid[b]) {
    mjtNum rotated[3], composed[4];
    mju_rotVecQuat(rotated, pos, m->body_quat + 4 * b);
    mju_add3(pos, rotated, m->body_pos + 3 * b);
    mju_mulQuat(composed, m->body_quat + 4 * b, quat);
    mju_copy4(quat, composed);
  }
  mju_normalize4(quat);
  mju_quat2Mat(mat, quat);
}

bool IsDiagonal(const std::vector<double>& a, int n) {
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      if (i != j && a[i * n + j] != 0.0) return false;
    }
  }
  return true;
}

bool Configure(const mjModel* m, int instance, Element* e) {
  ConfigReader c(m, instance, kPluginName);
  if (!c.VersionMatches()) return false;
  const std::vector<std::string> first = SiteNames(c, kSite1), second = SiteNames(c, kSite2);
  if (first.empty()) c.Fail(kSite1, "", "name", "is required (name of a site, or a list of names)");
  if (c.ok() && second.empty()) c.Fail(kSite2, "", "name", "is required (name of a site, or a list of names)");
  if (!c.ok()) return false;
  if (first.size() != second.size()) {
    char what[128];
    std::snprintf(what, sizeof(what), "lists %zu sites, site1 lists %zu: one site2 per site1",
                  second.size(), first.size());
    c.Fail(kSite2, c.String(kSite2).c_str(), "name", what);
    return false;
  }
  for (size_t i = 0; i < first.size(); ++i) {
    Pair pair;
    pair.site1 = SiteId(c, m, kSite1, first[i]);
    if (!c.ok()) return false;
    pair.site2 = SiteId(c, m, kSite2, second[i]);
    if (!c.ok()) return false;
    pair.body1 = m->site_bodyid[pair.site1];
    pair.body2 = m->site_bodyid[pair.site2];
    if (pair.body1 == pair.body2) {
      c.Fail(kSite2, second[i].c_str(), "name", "is on the same body as its site1: the element would do nothing");
      return false;
    }
    mjtNum p1[3], p2[3], R1[9], R2[9], r[3];
    ReferencePose(m, pair.site1, p1, R1);
    ReferencePose(m, pair.site2, p2, R2);
    mju_sub3(r, p2, p1);
    mju_mulMatTVec3(pair.d0, R1, r);
    mju_mulMatTMat(pair.q0, R1, R2, 3, 3, 3);
    e->pairs.push_back(pair);
  }
  e->n = 6 * static_cast<int>(e->pairs.size());
  if (!ReadMatrix(c, kStiffness, kUnit, true, e->n, &e->K)) return false;
  if (!ReadMatrix(c, kDamping, kDampingUnit, false, e->n, &e->C)) return false;
  // Stiffness-proportional damping C = beta K: one number instead of a second matrix (a condensed
  // part's element has 1485 of them in each, written and parsed as text at every compile).
  const double beta = c.Real(kDampingBeta, NAN, "s");  // NaN: absent (a given value must be finite)
  if (!c.ok()) return false;
  if (!std::isnan(beta)) {
    if (beta < 0.0) {
      c.FailNumber(kDampingBeta, beta, "s", "must be >= 0 (C = damping_beta K)");
      return false;
    }
    if (!c.String(kDamping).empty()) {
      c.Fail(kDampingBeta, c.String(kDampingBeta).c_str(), "s", "and 'damping' are both given: set one of them");
      return false;
    }
    for (size_t i = 0; i < e->K.size(); ++i) e->C[i] = beta * e->K[i];
  }
  e->diagonal = IsDiagonal(e->K, e->n) && IsDiagonal(e->C, e->n);
  for (double v : e->C) e->damped = e->damped || v != 0.0;
  return true;
}

Element* Get(const mjData* d, int instance) {
  return reinterpret_cast<Element*>(d->plugin_data[instance]);
}

// ---------------------------------------------------------------------------- kinematics

// Rotation vector theta of a rotation matrix (row-major), |theta| <= pi.
void RotationVector(const mjtNum mat[9], mjtNum theta[3]) {
  mjtNum q[4];
  mju_mat2Quat(q, mat);
  if (q[0] < 0) {
    for (int i = 0; i < 4; ++i) q[i] = -q[i];
  }
  const mjtNum s = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  // theta = 2 atan2(s, w) v / s; -> 2 v for small s (first term of the series).
  const mjtNum factor = s > 1e-12 ? 2.0 * std::atan2(s, q[0]) / s : 2.0 / q[0];
  for (int i = 0; i < 3; ++i) theta[i] = factor * q[i + 1];
}

// Coefficient c(phi) of [theta]x^2 in the inverse left Jacobian of SO(3):
// J_l^-1 = I - 1/2 [theta]x + c [theta]x^2,  c = 1/phi^2 - (1 + cos phi) / (2 phi sin phi).
mjtNum InverseJacobianCoefficient(mjtNum phi) {
  if (phi < 1e-3) return 1.0 / 12.0 + phi * phi / 720.0;  // series; next term phi^4/30240
  return 1.0 / (phi * phi) - (1.0 + std::cos(phi)) / (2.0 * phi * std::sin(phi));
}

// out = J_l^-1(theta) v (sign = -1) or J_l^-T(theta) v (sign = +1).
void ApplyInverseJacobian(const mjtNum theta[3], const mjtNum v[3], mjtNum sign, mjtNum out[3]) {
  const mjtNum phi = mju_norm3(theta);
  const mjtNum c = InverseJacobianCoefficient(phi);
  mjtNum tv[3], ttv[3];
  mju_cross(tv, theta, v);
  mju_cross(ttv, theta, tv);
  for (int i = 0; i < 3; ++i) out[i] = v[i] + sign * 0.5 * tv[i] + c * ttv[i];
}

void MulMat(const std::vector<double>& a, const mjtNum* x, int n, bool diagonal, mjtNum* y) {
  if (diagonal) {
    for (int i = 0; i < n; ++i) y[i] = a[i * n + i] * x[i];
    return;
  }
  for (int i = 0; i < n; ++i) {
    mjtNum s = 0;
    const double* row = a.data() + static_cast<size_t>(i) * n;
    for (int j = 0; j < n; ++j) s += row[j] * x[j];
    y[i] = s;
  }
}

// ---------------------------------------------------------------------------- callbacks

int NState(const mjModel*, int) { return 0; }

int Init(const mjModel* m, mjData* d, int instance) {
  last_error[0] = '\0';
  Element* e = new (std::nothrow) Element;
  if (!e) return -1;
  if (!Configure(m, instance, e)) {
    delete e;
    return -1;
  }
  d->plugin_data[instance] = reinterpret_cast<uintptr_t>(e);
  return 0;
}

void Destroy(mjData* d, int instance) {
  delete Get(d, instance);
  d->plugin_data[instance] = 0;
}

void Reset(const mjModel*, mjtNum*, void*, int) {}

// Adds the element's spring and damper forces to qfrc_passive.
void Compute(const mjModel* m, mjData* d, int instance, int) {
  const Element* e = Get(d, instance);
  const int n = e->n;
  const size_t np = e->pairs.size();
  // Stack scratch for the usual small element (one pair); heap for a part's condensed stiffness.
  mjtNum small[4 * 6];
  std::vector<mjtNum> large;
  mjtNum* buffer = small;
  if (np > 1) {
    large.resize(4 * static_cast<size_t>(n));
    buffer = large.data();
  }
  mjtNum* strain = buffer;          // e, 6 per pair
  mjtNum* g = buffer + n;           // K e + C e'
  mjtNum* rate = buffer + 2 * n;    // e'
  mjtNum* gc = buffer + 3 * n;

  // Deformation e_i = (d, theta) of every pair, in its site-1 frame.
  for (size_t i = 0; i < np; ++i) {
    const Pair& pair = e->pairs[i];
    const mjtNum* p1 = d->site_xpos + 3 * pair.site1;
    const mjtNum* p2 = d->site_xpos + 3 * pair.site2;
    const mjtNum* R1 = d->site_xmat + 9 * pair.site1;
    const mjtNum* R2 = d->site_xmat + 9 * pair.site2;
    mjtNum r[3], rel[9], deformed[9];
    mjtNum* s = strain + 6 * i;
    mju_sub3(r, p2, p1);
    mju_mulMatTVec3(s, R1, r);
    for (int k = 0; k < 3; ++k) s[k] -= pair.d0[k];
    mju_mulMatTMat(rel, R1, R2, 3, 3, 3);
    mju_mulMatMatT(deformed, rel, pair.q0, 3, 3, 3);
    RotationVector(deformed, s + 3);
  }

  // g = K e + C e' (each part switched off with MuJoCo's spring / damper disable flags).
  const int disable = m->opt.disableflags;
  for (int k = 0; k < n; ++k) g[k] = 0;
  if (!(disable & mjDSBL_SPRING)) MulMat(e->K, strain, n, e->diagonal, g);

  // Deformation rate e'_i = (R1^T (v2 - v1 - w1 x r), J_l^-1 R1^T (w2 - w1)); v at p2 and p1.
  if (e->damped && !(disable & mjDSBL_DAMPER)) {
    for (size_t i = 0; i < np; ++i) {
      const Pair& pair = e->pairs[i];
      const mjtNum* R1 = d->site_xmat + 9 * pair.site1;
      mjtNum vel1[6], vel2[6], r[3];  // (angular, linear) at the site origins, world frame
      mju_sub3(r, d->site_xpos + 3 * pair.site2, d->site_xpos + 3 * pair.site1);
      mj_objectVelocity(m, d, mjOBJ_SITE, pair.site1, vel1, 0);
      mj_objectVelocity(m, d, mjOBJ_SITE, pair.site2, vel2, 0);
      mjtNum dv[3], wxr[3], wrel[3], tmp[3];
      mju_cross(wxr, vel1, r);
      for (int k = 0; k < 3; ++k) dv[k] = vel2[3 + k] - vel1[3 + k] - wxr[k];
      mju_mulMatTVec3(rate + 6 * i, R1, dv);
      for (int k = 0; k < 3; ++k) tmp[k] = vel2[k] - vel1[k];
      mju_mulMatTVec3(wrel, R1, tmp);
      ApplyInverseJacobian(strain + 6 * i + 3, wrel, -1.0, rate + 6 * i + 3);
    }
    MulMat(e->C, rate, n, e->diagonal, gc);
    for (int k = 0; k < n; ++k) g[k] += gc[k];
  }

  // Per pair, the world wrench at p2: f = R1 g_d, m = R1 J_l^-T g_theta; (+f, +m) on body 1,
  // (-f, -m) on body 2.
  for (size_t i = 0; i < np; ++i) {
    const Pair& pair = e->pairs[i];
    const mjtNum* R1 = d->site_xmat + 9 * pair.site1;
    const mjtNum* p2 = d->site_xpos + 3 * pair.site2;
    const mjtNum* gi = g + 6 * i;
    mjtNum f[3], mt[3], mw[3];
    mju_mulMatVec3(f, R1, gi);
    ApplyInverseJacobian(strain + 6 * i + 3, gi + 3, 1.0, mt);
    mju_mulMatVec3(mw, R1, mt);
    mj_applyFT(m, d, f, mw, p2, pair.body1, d->qfrc_passive);
    mjtNum nf[3] = {-f[0], -f[1], -f[2]}, nm[3] = {-mw[0], -mw[1], -mw[2]};
    mj_applyFT(m, d, nf, nm, p2, pair.body2, d->qfrc_passive);
  }
}

}  // namespace

void RegisterPlugin() {
  plugin::RegisterPlugin(kPluginName, mjPLUGIN_PASSIVE, kAttributes,
                         sizeof(kAttributes) / sizeof(kAttributes[0]), NState, Init, Destroy, Reset,
                         Compute, nullptr);
}

}  // namespace stagesim::flexure

// The only exported symbol: the reason of the last failed init() on this thread ("" if none), for
// stagesim.mjcf to put into its ModelError.
extern "C" __attribute__((visibility("default"))) const char* stagesim_flexure_last_error() {
  return stagesim::plugin::last_error;
}

mjPLUGIN_LIB_INIT(stagesim_flexure) { stagesim::flexure::RegisterPlugin(); }
