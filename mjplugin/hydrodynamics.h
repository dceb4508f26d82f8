// movingmass.hydrodynamics: ideal-fluid hydrodynamics of a rigid hull on a free joint
// (added inertia, Kirchhoff/Munk velocity terms, buoyancy) as a passive MuJoCo engine plugin.
// Equations: mjplugin/README.md and notes/SPEC_HYDRO.md. Python twin: movingmass.callback.

#ifndef MOVINGMASS_MJPLUGIN_HYDRODYNAMICS_H_
#define MOVINGMASS_MJPLUGIN_HYDRODYNAMICS_H_

#include <mujoco/mujoco.h>

#ifdef __cplusplus
extern "C" {
#endif

// the registered plugin name and its configuration attributes (MJCF <config key=.../>)
#define MMH_PLUGIN_NAME "movingmass.hydrodynamics"
#define MMH_ATTR_DENSITY "density"              // fluid density rho [kg/m^3], required
#define MMH_ATTR_VOLUME "volume"                // displaced volume V [m^3] or "auto"
#define MMH_ATTR_CENTRE "centre"                // centre of buoyancy "x y z" [m], body frame, or "auto"
#define MMH_ATTR_ADDED_INERTIA "added_inertia"  // 21 or 36 numbers (SI) or "auto"
#define MMH_AUTO "auto"                         // derive from the body's single ellipsoid geom
#define MMH_NATTRIBUTE 4

// One plugin instance: everything compute needs, fixed at model compile time.
typedef struct mmhHydro_ {
  int instance;      // plugin instance id
  int body;          // hull body id
  int dofadr;        // first dof of the hull's free joint: (v_w [3], Omega [3])
  int first;         // 1: the model's first instance of this plugin (rebuilds and factors M)
  int madr[21];      // addresses in mjData.M of the free-joint block's lower triangle (r >= c)
  mjtNum density;    // rho [kg/m^3]
  mjtNum volume;     // V [m^3]
  mjtNum centre[3];  // centre of buoyancy c, body frame [m]
  mjtNum theta[36];  // added inertia about the body origin, body axes, (Omega, v), row-major
} mmhHydro;

// Read and check an instance's configuration. Returns 0 on success; on failure -1 with a message
// naming the instance, the attribute and the bad value in err.
int mmh_hydro_configure(const mjModel* m, int instance, mmhHydro* h, char* err, int errsz);

// M(free-joint block) += J^T Theta J, J = [[0, I], [R^T, 0]] (only the stored lower triangle).
void mmh_hydro_add_mass(const mjModel* m, mjData* d, const mmhHydro* h);

// qfrc_passive += Kirchhoff/Munk terms, the J-dot term and buoyancy at the centre of buoyancy.
void mmh_hydro_add_forces(const mjModel* m, mjData* d, const mmhHydro* h);

// Register the plugin with MuJoCo (idempotent).
void mmh_hydro_register(void);

#ifdef __cplusplus
}
#endif

#endif  // MOVINGMASS_MJPLUGIN_HYDRODYNAMICS_H_
