// Added inertia of a rigid ellipsoid in an ideal fluid; see ellipsoid.h.

#include "ellipsoid.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

// Carlson (1995), "Numerical computation of real or complex elliptic integrals", algorithm for R_D.
// The duplication step divides the spread of (x, y, z) by 4; stopping at a relative spread of 1e-4
// leaves a series remainder of order 1e-24, far below double round-off, so the result is
// accurate to a few ulp for every shape.
double mmh_carlson_rd(double x, double y, double z) {
  const double c1 = 3.0 / 14.0, c2 = 1.0 / 6.0, c3 = 9.0 / 22.0, c4 = 3.0 / 26.0;
  const double c5 = 0.25 * c3, c6 = 1.5 * c4;
  double sum = 0.0, fac = 1.0, ave, dx, dy, dz;
  for (int it = 0; it < 200; it++) {
    double sx = sqrt(x), sy = sqrt(y), sz = sqrt(z);
    double lam = sx * (sy + sz) + sy * sz;
    sum += fac / (sz * (z + lam));
    fac *= 0.25;
    x = 0.25 * (x + lam);
    y = 0.25 * (y + lam);
    z = 0.25 * (z + lam);
    ave = 0.2 * (x + y + 3.0 * z);
    dx = (ave - x) / ave;
    dy = (ave - y) / ave;
    dz = (ave - z) / ave;
    if (fmax(fabs(dx), fmax(fabs(dy), fabs(dz))) < 1e-4) break;
  }
  double ea = dx * dy, eb = dz * dz, ec = ea - eb, ed = ea - 6.0 * eb, ee = ed + ec + ec;
  return 3.0 * sum + fac * (1.0 + ed * (-c1 + c5 * ed - c6 * dz * ee)
                            + dz * (c2 * ee + dz * (-c3 * ec + dz * c4 * ea))) / (ave * sqrt(ave));
}


void mmh_ellipsoid_kappas(const double a[3], double kappa[3]) {
  double s[3] = {a[0] * a[0], a[1] * a[1], a[2] * a[2]};
  double abc = a[0] * a[1] * a[2];
  for (int i = 0; i < 3; i++) {
    kappa[i] = 2.0 / 3.0 * abc * mmh_carlson_rd(s[(i + 1) % 3], s[(i + 2) % 3], s[i]);
  }
}


// integrand of K_jk after l = scale exp(pi/2 sinh t), including dl/dt
static double pair_integrand(const double s[3], double abc, int j, int k, double scale, double t) {
  double l = scale * exp(0.5 * M_PI * sinh(t));
  double dl = l * 0.5 * M_PI * cosh(t);
  double delta = sqrt((s[0] + l) * (s[1] + l) * (s[2] + l));
  return abc / ((s[j] + l) * (s[k] + l) * delta) * dl;
}


// Double-exponential (exp-sinh) quadrature: the transformed integrand decays doubly
// exponentially at both ends (like l at l -> 0, like l^(-5/2) at l -> inf), so the trapezoid rule
// converges geometrically in 1/h. |t| <= 4.5 spans l / scale in [e^-70, e^70], beyond which the
// neglected tails are below 1e-28 relative for any aspect ratio up to 1e12. Halve h until two
// levels agree to 1e-14, then take one more level (the error roughly squares per level).
double mmh_pair_integral(const double a[3], int j, int k) {
  const double tmax = 4.5;
  double s[3] = {a[0] * a[0], a[1] * a[1], a[2] * a[2]};
  double abc = a[0] * a[1] * a[2];
  double scale = cbrt(s[0] * s[1] * s[2]);
  double h = 0.5;
  int n = (int)(tmax / h);
  double sum = 0.0;
  for (int i = -n; i <= n; i++) sum += pair_integrand(s, abc, j, k, scale, i * h);
  double val = h * sum;
  int converged = 0;
  for (int level = 1; level <= 14; level++) {
    h *= 0.5;
    n *= 2;
    for (int i = -n + 1; i < n; i += 2) sum += pair_integrand(s, abc, j, k, scale, i * h);
    double next = h * sum;
    double diff = fabs(next - val);
    val = next;
    if (converged) break;
    if (diff <= 1e-14 * fabs(next)) converged = 1;
  }
  return val;
}


void mmh_ellipsoid_added_inertia(const double a[3], double density, double theta[36]) {
  double kappa[3];
  double mass = density * 4.0 / 3.0 * M_PI * a[0] * a[1] * a[2];
  mmh_ellipsoid_kappas(a, kappa);
  memset(theta, 0, 36 * sizeof(double));
  for (int i = 0; i < 3; i++) {
    int j = (i + 1) % 3, k = (i + 2) % 3;
    theta[(3 + i) * 6 + 3 + i] = mass * kappa[i] / (2.0 - kappa[i]);
    double d = a[j] * a[j] - a[k] * a[k];
    // Lamb's (a_j^2-a_k^2)^2 (alpha_k-alpha_j) / (2(a_j^2-a_k^2) + (a_j^2+a_k^2)(alpha_j-alpha_k))
    // with alpha_k - alpha_j = (a_j^2 - a_k^2) K_jk: no 0/0 near an axis of revolution, and
    // exactly 0 about one (d == 0), as in hydro.py.
    if (d != 0.0) {
      double kk = mmh_pair_integral(a, j, k);
      theta[i * 6 + i] = mass / 5.0 * d * d * kk / (2.0 - (a[j] * a[j] + a[k] * a[k]) * kk);
    }
  }
}


void mmh_shift_added_inertia(const double theta_e[36], const double centre[3],
                             const double rot[9], double theta_b[36]) {
  // T = [[R^T, 0], [-R^T hat(c), R^T]]
  double t[36] = {0}, hc[9] = {0, -centre[2], centre[1], centre[2], 0, -centre[0],
                               -centre[1], centre[0], 0};
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) {
      double rt = rot[c * 3 + r];  // (R^T)_rc
      t[r * 6 + c] = rt;
      t[(3 + r) * 6 + 3 + c] = rt;
      double acc = 0.0;  // (R^T hat(c))_rc
      for (int q = 0; q < 3; q++) acc += rot[q * 3 + r] * hc[q * 3 + c];
      t[(3 + r) * 6 + c] = -acc;
    }
  }
  double tmp[36], out[36];
  for (int r = 0; r < 6; r++) {  // tmp = Theta_E T
    for (int c = 0; c < 6; c++) {
      double acc = 0.0;
      for (int q = 0; q < 6; q++) acc += theta_e[r * 6 + q] * t[q * 6 + c];
      tmp[r * 6 + c] = acc;
    }
  }
  for (int r = 0; r < 6; r++) {  // out = T^T tmp
    for (int c = 0; c < 6; c++) {
      double acc = 0.0;
      for (int q = 0; q < 6; q++) acc += t[q * 6 + r] * tmp[q * 6 + c];
      out[r * 6 + c] = acc;
    }
  }
  for (int r = 0; r < 6; r++) {
    for (int c = 0; c < 6; c++) theta_b[r * 6 + c] = 0.5 * (out[r * 6 + c] + out[c * 6 + r]);
  }
}


double mmh_min_eigenvalue6(const double sym[36]) {
  double a[36];
  memcpy(a, sym, sizeof(a));
  double norm2 = 0.0;
  for (int i = 0; i < 36; i++) norm2 += a[i] * a[i];
  for (int sweep = 0; sweep < 100; sweep++) {
    double off = 0.0;
    for (int p = 0; p < 6; p++) {
      for (int q = p + 1; q < 6; q++) off += a[p * 6 + q] * a[p * 6 + q];
    }
    if (off <= 1e-32 * norm2) break;
    for (int p = 0; p < 6; p++) {
      for (int q = p + 1; q < 6; q++) {
        double apq = a[p * 6 + q];
        if (apq == 0.0) continue;
        double th = (a[q * 6 + q] - a[p * 6 + p]) / (2.0 * apq);
        double tt = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1.0));
        double c = 1.0 / sqrt(tt * tt + 1.0), s = tt * c;
        for (int k = 0; k < 6; k++) {  // columns p, q
          double akp = a[k * 6 + p], akq = a[k * 6 + q];
          a[k * 6 + p] = c * akp - s * akq;
          a[k * 6 + q] = s * akp + c * akq;
        }
        for (int k = 0; k < 6; k++) {  // rows p, q
          double apk = a[p * 6 + k], aqk = a[q * 6 + k];
          a[p * 6 + k] = c * apk - s * aqk;
          a[q * 6 + k] = s * apk + c * aqk;
        }
      }
    }
  }
  double low = a[0];
  for (int i = 1; i < 6; i++) low = fmin(low, a[i * 6 + i]);
  return low;
}
