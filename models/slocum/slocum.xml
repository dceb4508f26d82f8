<!--
  A Slocum G2 (200 m) underwater glider: the glider "comet" of L. Merckelbach et al., "A dynamic
  flight model for Slocum gliders and implications for turbulence microstructure measurements",
  J. Atmos. Oceanic Technol. 36(2), 2019, with the coefficients of their flight model
  (gliderflight 1.2.1), a 1.5 m hull, the pitch battery as the moving mass on the long-axis
  slide, and the +-230 cc buoyancy pump in the nose.

  Body axes as models/glider: e1 forward (the nose is +x), e2 starboard, e3 down in the body; at
  zero pitch the hull is MuJoCo's world turned by pi about x (quaternion (0, 1, 0, 0)).

  The physics is all here: the plugin instance hull_hydro gives the added inertia in the mass
  matrix, the Kirchhoff/Munk terms, buoyancy (with the pump's volume, the act of actuator "pump")
  and lift/drag/moments; the instance rudder (movingmass.surface) the rudder's force at its point,
  its deflection the hinge "rudder" held by the servo "rudder". Where every number comes from:
  README.md beside this file. The same
  vehicle as VehicleParams is the "vehicle" of renders/scenarios/slocum_g2.json.
-->
<mujoco model="slocum">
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
        <!-- rho0 = 1004 kg/m^3 (gliderflight's example for comet, Bornholm Basin); displaced
             volume V0 = 70/1004 m^3 (the glider's 70 kg, neutral at dV = 0). -->
        <config key="density" value="1004.0"/>
        <config key="volume" value="0.0697211155378486"/>
        <config key="centre" value="0.0 0.0 0.0"/>
        <!-- Added inertia, diagonal, (Omega1..3, v1..3), upper triangle by rows: rotational
             (0, 3.5072, 3.5072) kg m^2 (Lamb), m_f1 = 1.4 kg (gliderflight's k1 = 0.02 of
             70 kg; Lamb: 1.42), m_f2 = 35.516 kg (Lamb), m_f3 = 64.4 kg (gliderflight's
             k2 = 0.92 of 70 kg: hull and wings). README.md, "Added inertia". -->
        <config key="added_inertia" value="0.0 0.0 0.0 0.0 0.0 0.0
                                           3.5072 0.0 0.0 0.0 0.0
                                           3.5072 0.0 0.0 0.0
                                           1.4 0.0 0.0
                                           35.516 0.0
                                           64.4"/>
        <!-- K_L = 1/2 rho S (a_h + a_w), K_D0 = 1/2 rho S C_d0, K_D = 1/2 rho S C_d1 with
             rho 1004, S = 0.1 m^2, a_h = 3.8, a_w = 3.7343 (gliderflight's wing estimate,
             AR 7, sweep 43 deg), C_d0 = 0.15, C_d1 = 10.5 /rad^2. K_M: an estimate. -->
        <config key="forward_axis" value="1 0 0"/>
        <config key="down_axis" value="0 0 1"/>
        <config key="K_D0" value="7.53"/>
        <config key="K_D" value="527.1"/>
        <config key="K_L0" value="0"/>
        <config key="K_L" value="378.2203"/>
        <config key="K_M0" value="0"/>
        <config key="K_M" value="-100"/>
        <!-- Lateral terms: estimates (README.md, "Lateral coefficients"); zero at every
             vertical-plane glide. -->
        <config key="K_beta" value="-200"/>
        <config key="K_MY" value="100"/>
        <config key="K_p" value="-100"/>
        <config key="K_r" value="-100"/>
        <!-- Hull compressibility eps [1/Pa] (gliderflight's default): V = V0 (1 - eps p), p the
             gauge pressure at the centre of buoyancy; the pump's dV is not compressed. -->
        <config key="compressibility" value="5e-10"/>
        <config key="engine" value="pump"/>
      </instance>
    </plugin>
    <!-- The rudder: Slocum's whole vertical tail fin turns (README.md, "The rudder"). Its
         force only (the hull's added inertia already holds the vehicle's); lift sideways:
         down_axis = e2. K_L = 1/2 rho0 S_r a_r, K_D = 1/2 rho0 S_r a_r^2 / (pi AR) with
         AR = 1.143, a_r = 1.6686 /rad and the effective S_r = 2.17 x 0.0224 m^2 that comet's
         turn rate against its fin angle calibrates (README.md, "The rudder"; docs/realdata.md,
         "Turning on the rudder"); K_D0 = 0 (its profile drag is in the vehicle's C_d0). -->
    <plugin plugin="movingmass.surface">
      <instance name="rudder">
        <config key="forward_axis" value="1 0 0"/>
        <config key="down_axis" value="0 1 0"/>
        <config key="K_L" value="40.715639"/>
        <config key="K_D" value="18.922095"/>
      </instance>
    </plugin>
  </extension>

  <default>
    <default class="slocum">
      <default class="hull">
        <!-- Drawn only: the hull's physics is its <inertial> and the plugin. -->
        <geom type="ellipsoid" rgba="0.95 0.85 0.2 0.45" group="1" contype="0" conaffinity="0" mass="0"/>
        <default class="wing">
          <geom type="box" rgba="0.15 0.15 0.18 1" group="2" contype="0" conaffinity="0" mass="0"/>
        </default>
      </default>
      <default class="slider">
        <joint type="slide" damping="0" armature="0" frictionloss="0" limited="true"/>
      </default>
      <default class="battery">
        <geom type="cylinder" size="0.09 0.1" rgba="0.3 0.3 0.35 1" group="1" contype="0"
              conaffinity="0" mass="0" euler="0 1.5707963267948966 0"/>
      </default>
      <default class="servo">
        <!-- ctrl = u_int [N] along the slide (body axes), unlimited as in models/glider. -->
        <motor gear="1" ctrllimited="false"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hull" childclass="slocum">
      <freejoint name="hull"/>
      <plugin instance="hull_hydro"/>
      <!-- Hull (all but the pitch battery) 61 kg, CG 2.97 mm below the centre of buoyancy (with
           the battery at r_p3 = 0.03 m, the first moment M3 = 0.451 kg m that comet's static
           pitch relation fits: README.md, "The scenario"); inertia of a
           uniform solid spheroid (0.75, 0.11, 0.11) m of 61 kg minus 1e-6 kg m^2 per axis (the
           battery body carries it). -->
      <inertial pos="0 0 0.00297" mass="61.0" diaginertia="0.295239 7.010119 7.010119"/>
      <geom name="hull" class="hull" size="0.75 0.11 0.11"/>
      <!-- Swept wings at mid-hull; the vertical fin, which is the rudder, is body "rudder" below. -->
      <geom name="wing_port" class="wing" pos="-0.12 -0.3 0" size="0.06 0.2 0.004" euler="0 0 0.75"/>
      <geom name="wing_starboard" class="wing" pos="-0.12 0.3 0" size="0.06 0.2 0.004" euler="0 0 -0.75"/>
      <!-- The buoyancy pump in the nose, 0.55 m forward of the centre of buoyancy (README.md). -->
      <site name="engine" pos="0.55 0 0" size="0.03" rgba="0.1 0.5 0.9 1" group="3"/>
      <camera name="chase" pos="-0.2 -4.5 0.6" xyaxes="1 0 0 0 0.13 1" mode="track"/>
      <body name="mass" pos="0 0 0">
        <!-- The pitch battery, 9 kg (an estimate, README.md), a point mass at r_p (the slides'
             qpos). mass_x: the long-axis slide, r_p1 = 0.0254 (m_battpos - 0.75) [m] for
             m_battpos in [-0.1, 1.6] inches; mass_y, mass_z: held (lateral at 0, vertical at
             r_p3 = 0.03 m by the servos). -->
        <inertial pos="0 0 0" mass="9.0" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="mass_x" class="slider" axis="1 0 0" range="-0.02159 0.02159"/>
        <joint name="mass_y" class="slider" axis="0 1 0" range="-0.0635085296108588 0.0635085296108588"/>
        <joint name="mass_z" class="slider" axis="0 0 1" range="-0.0635085296108588 0.0635085296108588"/>
        <geom name="battery" class="battery" pos="0.35 0 0"/>
      </body>
      <!-- The rudder, the vertical fin on top (-e3) at the tail, turning about e3 through its
           centre (its point: README.md, "The rudder"). It only draws the fin and holds the
           deflection: a near-massless body (1e-12 kg, MuJoCo needs a mass on a hinge) whose
           hinge inertia is the armature, so the servo does not load the hull; its centre of
           mass at the hull's origin (the centre of buoyancy), so its weight makes no moment. -->
      <body name="rudder" pos="-0.72 0 -0.16">
        <inertial pos="0.72 0 0.16" mass="1e-12" diaginertia="1e-12 1e-12 1e-12"/>
        <joint name="rudder" type="hinge" axis="0 0 1" range="-0.425 0.425" armature="0.001"
               damping="0" frictionloss="0"/>
        <geom name="fin" class="wing" size="0.07 0.004 0.08"/>
        <plugin instance="rudder"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="u_x" class="servo" joint="mass_x"/>
    <motor name="u_y" class="servo" joint="mass_y"/>
    <motor name="u_z" class="servo" joint="mass_z"/>
    <!-- The pump: ctrl = dV-dot [m^3/s] within +-5.5e-5 (55 cc/s, comet's fastest), act = dV
         within +-2.3e-4 m^3 (+-230 cc); gain 0: the plugin reads its act. -->
    <general name="pump" site="engine" dyntype="integrator" gaintype="fixed" gainprm="0"
             biastype="none" ctrllimited="true" ctrlrange="-5.5e-05 5.5e-05"
             actlimited="true" actrange="-0.00023 0.00023"/>
    <!-- The rudder servo: ctrl = the deflection [rad] within +-0.425 (README.md); kp, kv on the
         1e-3 kg m^2 armature: a 0.1 s response, well damped, stable at RK4 1 ms. -->
    <position name="rudder" joint="rudder" kp="0.5" kv="0.05" ctrllimited="true"
              ctrlrange="-0.425 0.425"/>
  </actuator>

  <keyframe>
    <!-- home: neutral (dV = 0: 61 + 9 kg = rho0 V0) at rest and level (quaternion (0, 1, 0, 0)),
         the battery at r_p = (0, 0, 0.03) m held by u_int = -mbar g e3. An exact equilibrium
         (tests/test_models.py). The rudder straight. -->
    <key name="home" qpos="0 0 0 0 1 0 0 0 0 0.03 0" qvel="0 0 0 0 0 0 0 0 0 0" act="0"
         ctrl="0 0 -88.29 0 0"/>
  </keyframe>
</mujoco>
