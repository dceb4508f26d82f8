<!--
  ROGUE, the laboratory underwater glider of N. E. Leonard and J. G. Graver, "Model-based feedback
  control of autonomous underwater gliders", IEEE J. Oceanic Engineering 26(4), 2001, with the
  numbers published there: an ellipsoidal hull with wings and a tail, a 2 kg moving mass on
  three slides, and a buoyancy engine (a displaced-volume change at the centre of buoyancy).

  Body axes are Leonard & Graver's: e1 forward (the nose is +x), e2 starboard, e3 down in the body. At
  zero pitch the body is MuJoCo's world rotated by pi about x (quaternion (0, 1, 0, 0)), so e3
  points along gravity.

  The physics is all here: the plugin instance hull_hydro gives the added inertia in the mass
  matrix, the Kirchhoff/Munk terms, buoyancy (with the engine's volume, the act of actuator
  "pump") and the lift/drag/moment of docs/hydrodynamics.md section 7, every number explicit. Plain MuJoCo
  runs this file once the plugin's library is loaded (mjplugin/README.md, "Loading").

  Where every number comes from: README.md beside this file. The same vehicle as VehicleParams is
  the "vehicle" of renders/scenarios/rogue_glide.json; movingmass.mujoco.model.build_model(params,
  "plugin", model="glider") builds this file from it (tests/test_glider_model.py checks that the
  two agree).
-->
<mujoco model="glider">
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4 at 1 ms (the project's validated step); MuJoCo's own fluid model off. Contacts off:
       every geom is drawn only (contype = conaffinity = 0), so nothing, not even the scene's
       seabed, can touch it, and MuJoCo's collision stage would otherwise cost ~8 % of every
       step finding that out. -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>

  <extension>
    <plugin plugin="movingmass.hydrodynamics">
      <instance name="hull_hydro">
        <!-- Fresh water (ROGUE flew in a tank), displaced volume 11.22e-3 m^3 (11.22 kg). -->
        <config key="density" value="1000.0"/>
        <config key="volume" value="0.01122"/>
        <config key="centre" value="0.0 0.0 0.0"/>
        <!-- Added inertia, diagonal in the body axes, (Omega1..3, v1..3) order, upper triangle by
             rows: rotational (0, 0.0476, 0.0476) kg m^2, translational m_f1 = 2, m_f2 = 8.27,
             m_f3 = 14 kg (README.md, "Added inertia"). -->
        <config key="added_inertia" value="0.0 0.0 0.0 0.0 0.0 0.0
                                           0.0476 0.0 0.0 0.0 0.0
                                           0.0476 0.0 0.0 0.0
                                           2.0 0.0 0.0
                                           8.27 0.0
                                           14.0"/>
        <!-- Lift, drag and pitch moment of docs/hydrodynamics.md section 7 with ROGUE's coefficients
             (Leonard & Graver 2001): K_D0 [kg/m], K_D [kg/(m rad^2)], K_L0 [kg/m],
             K_L [kg/(m rad)], K_M0 [kg], K_M [kg/rad]. -->
        <config key="forward_axis" value="1 0 0"/>
        <config key="down_axis" value="0 0 1"/>
        <config key="K_D0" value="18"/>
        <config key="K_D" value="109"/>
        <config key="K_L0" value="0"/>
        <config key="K_L" value="306"/>
        <config key="K_M0" value="0"/>
        <config key="K_M" value="-36.5"/>
        <!-- Lateral terms: our choices (Leonard & Graver give none for ROGUE; README.md, "Lateral
             coefficients"): side force K_beta [kg/(m rad)], yaw weathervane K_MY [kg/rad], roll
             and yaw rate damping K_p, K_r [kg s/rad]. Zero at every vertical-plane glide. -->
        <config key="K_beta" value="-50"/>
        <config key="K_MY" value="30"/>
        <config key="K_p" value="-20"/>
        <config key="K_r" value="-20"/>
        <!-- The engine's volume dV is the act of this actuator. -->
        <config key="engine" value="pump"/>
      </instance>
    </plugin>
  </extension>

  <default>
    <default class="glider">
      <default class="hull">
        <!-- Drawn only: the hull's physics is its <inertial> and the plugin. -->
        <geom type="ellipsoid" rgba="0.95 0.75 0.2 0.35" group="1" contype="0" conaffinity="0" mass="0"/>
        <default class="wing">
          <geom type="box" rgba="0.2 0.2 0.25 1" group="2" contype="0" conaffinity="0" mass="0"/>
        </default>
      </default>
      <default class="slider">
        <!-- The point mass slides freely (no damping, armature or friction), inside the box
             +- a_i/sqrt(3) of the hull ellipsoid (the largest box inscribed in it). -->
        <joint type="slide" damping="0" armature="0" frictionloss="0" limited="true"/>
      </default>
      <default class="mass">
        <geom type="sphere" size="0.02" rgba="0.75 0.1 0.1 1" group="1" contype="0" conaffinity="0" mass="0"/>
      </default>
      <default class="servo">
        <!-- ctrl = u_int [N] along the slide (body axes), unlimited as in models/movingmass. -->
        <motor gear="1" ctrllimited="false"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hull" childclass="glider">
      <freejoint name="hull"/>
      <plugin instance="hull_hydro"/>
      <!-- Hull mass m_h = 8.22 kg (Leonard & Graver), CG at the centre of buoyancy (r_g = 0).
           Inertia about the CG: J_b = diag(0.0368, 0.0524, 0.0524) kg m^2 (pitch: 0.1 kg m^2 hull
           plus fluid minus the fluid's 0.0476; README.md) minus 1e-6 kg m^2 per axis, which the
           mass body carries instead (MuJoCo needs a non-zero inertia on a moving body). -->
      <inertial pos="0 0 0" mass="8.22" diaginertia="0.036799 0.052399 0.052399"/>
      <!-- Hull ellipsoid: semi-axes (0.2395, 0.1057, 0.1057) m, volume 11.22e-3 m^3 (README.md). -->
      <geom name="hull" class="hull" size="0.2395 0.1057 0.1057" pos="0 0 0"/>
      <!-- Wings across e2 just aft of the centre, a vertical fin on top (-e3) at the tail and a
           horizontal tailplane: drawn only (their lift is in the plugin's coefficients). -->
      <geom name="wings" class="wing" pos="-0.03 0 0" size="0.05 0.36 0.004"/>
      <geom name="fin" class="wing" pos="-0.25 0 -0.07" size="0.045 0.003 0.06"/>
      <geom name="tailplane" class="wing" pos="-0.25 0 0" size="0.035 0.12 0.003"/>
      <!-- The buoyancy engine: a bladder at the centre of buoyancy (no moment). -->
      <site name="engine" pos="0 0 0" size="0.015" rgba="0.1 0.5 0.9 1" group="3"/>
      <!-- Tracks the hull from its starboard side (a "track" camera keeps the world orientation
           it has at qpos0, where the body frame is the world frame). -->
      <camera name="chase" pos="-0.05 -1.6 0.3" xyaxes="1 0 0 0 0.2 1" mode="track"/>
      <body name="mass" pos="0 0 0">
        <!-- The moving mass mbar = 2.0 kg (Leonard & Graver), a point mass at r_p (the slides'
             qpos); inertia 1e-6 kg m^2 (see above). -->
        <inertial pos="0 0 0" mass="2.0" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="mass_x" class="slider" axis="1 0 0" range="-0.13827538947091536 0.13827538947091536"/>
        <joint name="mass_y" class="slider" axis="0 1 0" range="-0.06102592345334345 0.06102592345334345"/>
        <joint name="mass_z" class="slider" axis="0 0 1" range="-0.06102592345334345 0.06102592345334345"/>
        <geom name="mass" class="mass"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="u_x" class="servo" joint="mass_x"/>
    <motor name="u_y" class="servo" joint="mass_y"/>
    <motor name="u_z" class="servo" joint="mass_z"/>
    <!-- The buoyancy engine: ctrl = pump rate dV-dot [m^3/s] within +-1e-5 (10 mL/s), act = dV
         [m^3] integrated and clamped to the stroke [-1.5e-3, -0.5e-3] (net buoyancy m0 from
         +0.5 to -0.5 kg; neutral at dV = -1e-3). It exerts no force itself (gain 0): the plugin
         reads its act. -->
    <general name="pump" site="engine" dyntype="integrator" gaintype="fixed" gainprm="0"
             biastype="none" ctrllimited="true" ctrlrange="-1e-05 1e-05"
             actlimited="true" actrange="-0.0015 -0.0005"/>
  </actuator>

  <keyframe>
    <!-- home: neutrally trimmed at rest, level (quaternion (0, 1, 0, 0): e3 down), the engine at
         dV = -1e-3 m^3 (m0 = 0), the mass 4 cm below the centre of buoyancy (r_p3 of Leonard &
         Graver), held by u_int = -mbar g e3. An exact equilibrium (what tests/test_models.py
         checks to round-off). -->
    <key name="home" qpos="0 0 0 0 1 0 0 0 0 0.04" qvel="0 0 0 0 0 0 0 0 0" act="-0.001"
         ctrl="0 0 -19.62 0"/>
    <!-- glide: the steady glide of Leonard & Graver's table at xi = -30 deg, V = 0.30 m/s with
         r_p3 = 0.04 m (movingmass.analysis.glide.steady_glide): pitch theta = -23.7405 deg
         (quaternion (0, cos(theta/2), 0, sin(theta/2))), alpha = +6.2595 deg, world velocity
         0.30 (cos 30 deg, 0, -sin 30 deg) m/s, the mass at r_p = (0.41273 cm, 0, 4 cm), engine
         volume dV = -1.35415e-3 m^3 (m0 = +0.35415 kg), held by the constant u_int = -mbar g Gamma.
         An equilibrium, but an unstable one under a constant ctrl (the mass is then free to run
         along e1: eigenvalue +6.99 1/s; Leonard & Graver servo its position): the potential-
         shaping controller of renders/scenarios/rogue_glide.json holds it (README.md). -->
    <key name="glide"
         qpos="0 0 0 0.0 0.9786159477148242 0.0 -0.20569595736964896 0.004127311569027597 0.0 0.04"
         qvel="0.25980762113533157 0.0 -0.15 0 0 0 0 0 0"
         act="-0.0013541459773720988"
         ctrl="-7.898907788856856 0.0 -17.959723153298786 0"/>
  </keyframe>
</mujoco>
