// movingmass.hydrodynamics: see hydrodynamics.h and README.md.

#include "hydrodynamics.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "ellipsoid.h"

#define MMH_MAXNUM 36  // most numbers any attribute takes

static const char* const kAttributes[MMH_NATTRIBUTE] = {
  MMH_ATTR_DENSITY, MMH_ATTR_VOLUME, MMH_ATTR_CENTRE, MMH_ATTR_ADDED_INERTIA,
};

//---------------------------------- configuration -------------------------------------------------

// an attribute's value, "" when absent from the MJCF
static const char* attribute(const mjModel* m, int instance, const char* name) {
  const char* value = mj_getPluginConfig(m, instance, name);
  return value ? value : "";
}

static int is_blank(const char* s) {
  for (; *s; s++) {
    if (*s != ' ' && *s != '\t' && *s != '\n' && *s != '\r') return 0;
  }
  return 1;
}

// absent or "auto" (surrounding blanks allowed)
static int is_auto(const char* s) {
  while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') s++;
  size_t n = strlen(MMH_AUTO);
  return (!*s) || (!strncmp(s, MMH_AUTO, n) && is_blank(s + n));
}

// Parse whitespace-separated finite numbers; *count gets how many there are (even beyond max).
// Returns 0, or -1 if a token is not a finite number.
static int parse_numbers(const char* s, mjtNum* out, int max, int* count) {
  *count = 0;
  while (1) {
    while (*s == ' ' || *s == '\t' || *s == '\n' || *s == '\r') s++;
    if (!*s) return 0;
    char* end;
    double x = strtod(s, &end);
    if (end == s || !isfinite(x) ||
        (*end && *end != ' ' && *end != '\t' && *end != '\n' && *end != '\r')) {
      return -1;
    }
    if (*count < max) out[*count] = x;
    (*count)++;
    s = end;
  }
}

// the single ellipsoid geom of a body, or -1 with a message
static int single_ellipsoid(const mjModel* m, int body, const char* what, const char* prefix,
                            char* err, int errsz) {
  int found = -1, count = 0;
  for (int g = m->body_geomadr[body]; g >= 0 && g < m->body_geomadr[body] + m->body_geomnum[body];
       g++) {
    if (m->geom_type[g] == mjGEOM_ELLIPSOID) {
      found = g;
      count++;
    }
  }
  if (count != 1) {
    snprintf(err, errsz, "%s%s=\"auto\" needs exactly one ellipsoid geom on the body, found %d",
             prefix, what, count);
    return -1;
  }
  return found;
}

int mmh_hydro_configure(const mjModel* m, int instance, mmhHydro* h, char* err, int errsz) {
  char prefix[300];
  const char* iname = m->names + m->name_pluginadr[instance];
  memset(h, 0, sizeof(*h));
  h->instance = instance;

  // the hull body: the instance must be attached to a body with a free joint under the world
  h->body = -1;
  for (int b = 0; b < m->nbody; b++) {
    if (m->body_plugin[b] == instance) h->body = b;
  }
  if (h->body < 0) {
    snprintf(err, errsz, MMH_PLUGIN_NAME " instance '%s': must be instanced on a body "
             "(<body ...><plugin instance=\"%s\"/></body>)", iname, iname);
    return -1;
  }
  const char* bname = m->names + m->name_bodyadr[h->body];
  snprintf(prefix, sizeof(prefix), MMH_PLUGIN_NAME " instance '%s' on body '%s': ", iname, bname);
  int jnt = m->body_jntadr[h->body];
  if (m->body_parentid[h->body] != 0 || m->body_jntnum[h->body] != 1 ||
      m->jnt_type[jnt] != mjJNT_FREE) {
    snprintf(err, errsz, "%sthe body must be a child of the world with a free joint as its only "
             "joint", prefix);
    return -1;
  }
  h->dofadr = m->jnt_dofadr[jnt];

  // addresses of the free-joint 6x6 block in the sparse lower triangle M (row r, column c <= r)
  if (m->dof_simplenum[h->dofadr]) {
    snprintf(err, errsz, "%sMuJoCo stores this body's mass matrix as diagonal (a 'simple' body: no "
             "child bodies, centre of mass at the body origin, principal axes = body axes), which "
             "cannot hold the added inertia's couplings; offset its inertial frame (e.g. the "
             "<inertial pos>) or give it a child body", prefix);
    return -1;
  }
  int n = 0;
  for (int r = 0; r < 6; r++) {
    int row = h->dofadr + r, adr = m->M_rowadr[row];
    for (int c = 0; c <= r; c++) {
      int found = -1;
      for (int k = 0; k < m->M_rownnz[row]; k++) {
        if (m->M_colind[adr + k] == h->dofadr + c) found = adr + k;
      }
      if (found < 0) {
        snprintf(err, errsz, "%sthe free joint's block of the mass matrix is not fully stored "
                 "(entry %d, %d missing)", prefix, r, c);
        return -1;
      }
      h->madr[n++] = found;
    }
  }

  // density (required, positive)
  mjtNum buf[MMH_MAXNUM];
  int count;
  const char* value = attribute(m, instance, MMH_ATTR_DENSITY);
  if (is_blank(value)) {
    snprintf(err, errsz, "%s" MMH_ATTR_DENSITY " is required (fluid density [kg/m^3])", prefix);
    return -1;
  }
  if (parse_numbers(value, buf, MMH_MAXNUM, &count) || count != 1 || buf[0] <= 0) {
    snprintf(err, errsz, "%s" MMH_ATTR_DENSITY " must be one positive number [kg/m^3], got \"%s\"",
             prefix, value);
    return -1;
  }
  h->density = buf[0];

  // volume
  value = attribute(m, instance, MMH_ATTR_VOLUME);
  if (is_auto(value)) {
    int g = single_ellipsoid(m, h->body, MMH_ATTR_VOLUME, prefix, err, errsz);
    if (g < 0) return -1;
    const mjtNum* a = m->geom_size + 3 * g;
    h->volume = 4.0 / 3.0 * mjPI * a[0] * a[1] * a[2];
  } else {
    if (parse_numbers(value, buf, MMH_MAXNUM, &count) || count != 1 || buf[0] <= 0) {
      snprintf(err, errsz, "%s" MMH_ATTR_VOLUME " must be one positive number [m^3] or \"auto\", "
               "got \"%s\"", prefix, value);
      return -1;
    }
    h->volume = buf[0];
  }

  // centre of buoyancy
  value = attribute(m, instance, MMH_ATTR_CENTRE);
  if (is_auto(value)) {
    int g = single_ellipsoid(m, h->body, MMH_ATTR_CENTRE, prefix, err, errsz);
    if (g < 0) return -1;
    mju_copy3(h->centre, m->geom_pos + 3 * g);
  } else {
    if (parse_numbers(value, buf, MMH_MAXNUM, &count) || count != 3) {
      snprintf(err, errsz, "%s" MMH_ATTR_CENTRE " must be 3 numbers \"x y z\" [m] or \"auto\", "
               "got \"%s\"", prefix, value);
      return -1;
    }
    mju_copy3(h->centre, buf);
  }

  // added inertia
  value = attribute(m, instance, MMH_ATTR_ADDED_INERTIA);
  if (is_auto(value)) {
    int g = single_ellipsoid(m, h->body, MMH_ATTR_ADDED_INERTIA, prefix, err, errsz);
    if (g < 0) return -1;
    mjtNum theta_e[36], rot[9];
    mmh_ellipsoid_added_inertia(m->geom_size + 3 * g, h->density, theta_e);
    mju_quat2Mat(rot, m->geom_quat + 4 * g);  // geom axes -> body axes
    mmh_shift_added_inertia(theta_e, m->geom_pos + 3 * g, rot, h->theta);
  } else {
    if (parse_numbers(value, buf, MMH_MAXNUM, &count)) {
      snprintf(err, errsz, "%s" MMH_ATTR_ADDED_INERTIA " must be numbers (21: the upper triangle "
               "row by row, or 36: row-major) or \"auto\", got \"%s\"", prefix, value);
      return -1;
    }
    if (count == 21) {
      int k = 0;
      for (int r = 0; r < 6; r++) {
        for (int c = r; c < 6; c++, k++) h->theta[r * 6 + c] = h->theta[c * 6 + r] = buf[k];
      }
    } else if (count == 36) {
      mjtNum scale = 0;
      for (int i = 0; i < 36; i++) scale = mju_max(scale, mju_abs(buf[i]));
      for (int r = 0; r < 6; r++) {
        for (int c = r + 1; c < 6; c++) {
          // the same relative tolerance as VehicleParams (round-off of a symmetric product)
          if (mju_abs(buf[r * 6 + c] - buf[c * 6 + r]) > 1e-12 * scale) {
            snprintf(err, errsz, "%s" MMH_ATTR_ADDED_INERTIA " must be symmetric, but entry "
                     "(%d, %d) = %.17g differs from (%d, %d) = %.17g", prefix, r, c,
                     buf[r * 6 + c], c, r, buf[c * 6 + r]);
            return -1;
          }
        }
      }
      for (int r = 0; r < 6; r++) {
        for (int c = 0; c < 6; c++) h->theta[r * 6 + c] = 0.5 * (buf[r * 6 + c] + buf[c * 6 + r]);
      }
    } else {
      snprintf(err, errsz, "%s" MMH_ATTR_ADDED_INERTIA " must have 21 numbers (the upper "
               "triangle row by row) or 36 (row-major), got %d", prefix, count);
      return -1;
    }
    mjtNum scale = 0;
    for (int i = 0; i < 36; i++) scale = mju_max(scale, mju_abs(h->theta[i]));
    mjtNum low = mmh_min_eigenvalue6(h->theta);
    // a kinetic energy is never negative; allow the round-off of eigenvalues, 1e-12 of the scale
    if (low < -1e-12 * scale) {
      snprintf(err, errsz, "%s" MMH_ATTR_ADDED_INERTIA " must be positive semi-definite, but its "
               "smallest eigenvalue is %.6g", prefix, low);
      return -1;
    }
  }
  return 0;
}

//---------------------------------- physics -------------------------------------------------------

void mmh_hydro_add_mass(const mjModel* m, mjData* d, const mmhHydro* h) {
  const mjtNum* R = d->xmat + 9 * h->body;  // body -> world
  const mjtNum* T = h->theta;
  mjtNum a[36];  // A = J^T Theta J on the free joint's dofs (lin, ang)
  mjtNum t22rt[9], t21[9];
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) {
      mjtNum acc = 0;  // (T22 R^T)_rc
      for (int q = 0; q < 3; q++) acc += T[(3 + r) * 6 + 3 + q] * R[c * 3 + q];
      t22rt[r * 3 + c] = acc;
      t21[r * 3 + c] = T[(3 + r) * 6 + c];
    }
  }
  for (int r = 0; r < 3; r++) {
    for (int c = 0; c < 3; c++) {
      mjtNum ll = 0, la = 0;
      for (int q = 0; q < 3; q++) {
        ll += R[r * 3 + q] * t22rt[q * 3 + c];  // R T22 R^T
        la += R[r * 3 + q] * t21[q * 3 + c];    // R T21
      }
      a[r * 6 + c] = ll;
      a[r * 6 + 3 + c] = la;
      a[(3 + c) * 6 + r] = la;                       // A_ang,lin = T12 R^T = (R T21)^T
      a[(3 + r) * 6 + 3 + c] = T[r * 6 + c];         // T11
    }
  }
  int n = 0;
  for (int r = 0; r < 6; r++) {
    for (int c = 0; c <= r; c++) d->M[h->madr[n++]] += a[r * 6 + c];
  }
}

void mmh_hydro_add_forces(const mjModel* m, mjData* d, const mmhHydro* h) {
  const mjtNum* R = d->xmat + 9 * h->body;
  const mjtNum* T = h->theta;
  const mjtNum* qvel = d->qvel + h->dofadr;
  mjtNum* qfrc = d->qfrc_passive + h->dofadr;

  // body twist xi = (Omega, v), v = R^T v_w; fluid momenta (Pi_f, P_f) = Theta xi
  mjtNum xi[6], mom[6], w[6] = {0}, jdot[6];
  mju_copy3(xi, qvel + 3);
  mju_mulMatTVec3(xi + 3, R, qvel);
  mju_mulMatVec(mom, T, xi, 6, 6);

  // -Theta Jdot qdot = Theta (0, Omega x v)
  mju_cross(w + 3, xi, xi + 3);
  mju_mulMatVec(jdot, T, w, 6, 6);

  // tau = Pi_f x Omega + P_f x v + jdot_ang;  f = P_f x Omega + jdot_lin
  mjtNum tau[3], f[3], tmp[3], fw[3];
  mju_cross(tau, mom, xi);
  mju_cross(tmp, mom + 3, xi + 3);
  mju_addTo3(tau, tmp);
  mju_addTo3(tau, jdot);
  mju_cross(f, mom + 3, xi);
  mju_addTo3(f, jdot + 3);
  mju_mulMatVec3(fw, R, f);
  mju_addTo3(qfrc, fw);
  mju_addTo3(qfrc + 3, tau);

  // buoyancy rho V |g| against gravity, at the centre of buoyancy (off with gravity, like weight)
  if (!mjDISABLED(mjDSBL_GRAVITY)) {
    mjtNum fb[3], fbody[3], mb[3];
    mju_scl3(fb, m->opt.gravity, -h->density * h->volume);
    mju_addTo3(qfrc, fb);
    mju_mulMatTVec3(fbody, R, fb);
    mju_cross(mb, h->centre, fbody);
    mju_addTo3(qfrc + 3, mb);
  }
}

//---------------------------------- plugin callbacks ----------------------------------------------

static int hydro_nstate(const mjModel* m, int instance) {
  return 0;
}

// Parsed once per mjData (MuJoCo calls init for every new mjData, and the compiler makes one while
// compiling, so a bad configuration fails the compile with this message).
static int hydro_init(const mjModel* m, mjData* d, int instance) {
  char err[1000];
  mmhHydro* h = (mmhHydro*)malloc(sizeof(mmhHydro));
  if (!h) {
    mju_warning(MMH_PLUGIN_NAME ": out of memory");
    return -1;
  }
  if (mmh_hydro_configure(m, instance, h, err, sizeof(err))) {
    free(h);
    mju_warning("%s", err);
    return -1;
  }
  // first instance of this plugin in the model (MuJoCo calls passive plugins in instance order)
  h->first = 1;
  for (int i = 0; i < instance; i++) {
    if (m->plugin[i] == m->plugin[instance]) h->first = 0;
  }
  d->plugin_data[instance] = (uintptr_t)h;
  return 0;
}

static void hydro_destroy(mjData* d, int instance) {
  free((mmhHydro*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

// mj_copyData keeps dest's own plugin_data; the configuration depends on the model only
static void hydro_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  const mmhHydro* from = (const mmhHydro*)src->plugin_data[instance];
  mmhHydro* to = (mmhHydro*)dest->plugin_data[instance];
  if (!from) return;
  if (!to) {
    to = (mmhHydro*)malloc(sizeof(mmhHydro));
    if (!to) mju_error(MMH_PLUGIN_NAME ": out of memory");
    dest->plugin_data[instance] = (uintptr_t)to;
  }
  memcpy(to, from, sizeof(mmhHydro));
}

static void hydro_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
}

// mj_passive calls the passive plugins one after the other in instance order (after MuJoCo's own
// springs, dampers, fluid and mjcb_passive). The model's first instance of this plugin rebuilds
// M from the composite rigid-body inertia (mj_makeM; so the stage is idempotent when
// mj_forwardSkip re-runs it without the position stage), adds J^T Theta J for every instance, and
// factors M once (and re-projects the constraints with it); every instance then adds its own
// forces. No instance ever wipes another's augmentation, and the factor qLD that
// mj_fwdAcceleration and the integrators use includes all of them.
static void hydro_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  const mmhHydro* h = (const mmhHydro*)d->plugin_data[instance];
  if (!h) return;
  if (h->first) {
    mj_makeM(m, d);
    for (int i = instance; i < m->nplugin; i++) {
      if (m->plugin[i] == m->plugin[instance] && d->plugin_data[i]) {
        mmh_hydro_add_mass(m, d, (const mmhHydro*)d->plugin_data[i]);
      }
    }
    mj_factorM(m, d);
    // the position stage projected the constraints (efc_AR, for the dual solvers and the
    // regularization) with the rigid-body factor; redo it with M + A
    if (d->nefc) mj_projectConstraint(m, d);
  }
  mmh_hydro_add_forces(m, d, h);
}

void mmh_hydro_register(void) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = MMH_PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = MMH_NATTRIBUTE;
  plugin.attributes = kAttributes;
  plugin.nstate = hydro_nstate;
  plugin.init = hydro_init;
  plugin.destroy = hydro_destroy;
  plugin.copy = hydro_copy;
  plugin.reset = hydro_reset;
  plugin.compute = hydro_compute;
  mjp_registerPlugin(&plugin);
}
