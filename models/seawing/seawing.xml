<!--
  The Seawing underwater glider of S. Zhang, J. Yu, A. Zhang and F. Zhang, "Spiraling motion of
  underwater gliders: modeling, analysis, and experimental results", Ocean Engineering 60 (2013)
  1-13: a hull (Zhang's "static block") and one battery (the "movable block") that slides along
  the long axis to pitch and rotates about it to roll, its centre of mass 14 mm off the axis.
  The net buoyancy is a volume engine at the centre of buoyancy.

  Body axes as models/glider: e1 forward (the nose is +x), e2 starboard, e3 down in the body,
  origin at the centre of buoyancy; at zero pitch the hull is MuJoCo's world turned by pi about x
  (quaternion (0, 1, 0, 0)). The battery's slide qpos is Zhang's r_rx [m] and its hinge qpos is
  Zhang's rotation gamma [rad] (right-handed about +e1): its centre of mass is at
  (r_rx, -R sin gamma, R cos gamma), R = 0.014 m (README.md, "The battery").

  The physics is all here: the plugin instance hull_hydro gives the added inertia in the mass
  matrix, the Kirchhoff/Munk terms, buoyancy (with the engine's volume, the act of actuator
  "pump") and lift/drag/moments of Zhang's Table 3. Where every number comes from: README.md
  beside this file. The same vehicle as VehicleParams is the "vehicle" of
  renders/scenarios/seawing_spiral.json.
-->
<mujoco model="seawing">
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4 at 1 ms (the project's validated step); MuJoCo's own fluid model off; contacts off
       (every geom is drawn only). Joint limits stay on. -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>

  <extension>
    <plugin plugin="movingmass.hydrodynamics">
      <instance name="hull_hydro">
        <!-- rho = 1025 kg/m^3 (sea water; ours: only rho V enters); V = 65.28 kg / rho, Table 1's
             displaced mass (neutral at dV = 0: 54.28 + 11 kg). -->
        <config key="density" value="1025.0"/>
        <config key="volume" value="0.06368780487804878"/>
        <config key="centre" value="0.0 0.0 0.0"/>
        <!-- Added inertia (Omega1..3, v1..3), upper triangle by rows, Table 3: rotational
             (0.53, 7.88, 10.18) kg m^2, translational (1.48, 49.58, 65.92) kg, and the couplings
             of Table 3's C_A: 2.57 kg m between heave and pitch rate (v3, Omega2) and 3.61 kg m
             between sway and yaw rate (v2, Omega3), symmetric. README.md, "Added inertia". -->
        <config key="added_inertia" value="0.53 0.0 0.0 0.0 0.0 0.0
                                           7.88 0.0 0.0 0.0 2.57
                                           10.18 0.0 3.61 0.0
                                           1.48 0.0 0.0
                                           49.58 0.0
                                           65.92"/>
        <!-- Table 3, Leonard & Graver's form (docs/hydrodynamics.md): D = (K_D0 + K_D a^2) V^2,
             SF = K_beta b V^2, L = (K_L0 + K_L a) V^2 (K_L is Zhang's K_alpha), moments about
             the flow axes. Signs of K_M0 and K_MY: README.md, "Hydrodynamic coefficients". -->
        <config key="forward_axis" value="1 0 0"/>
        <config key="down_axis" value="0 0 1"/>
        <config key="K_D0" value="7.19"/>
        <config key="K_D" value="386.29"/>
        <config key="K_beta" value="-115.65"/>
        <config key="K_L0" value="-0.36"/>
        <config key="K_L" value="440.99"/>
        <config key="K_MR" value="-58.27"/>
        <config key="K_p" value="-19.83"/>
        <config key="K_M0" value="0.28"/>
        <config key="K_M" value="-65.84"/>
        <config key="K_q" value="-205.64"/>
        <config key="K_MY" value="34.1"/>
        <config key="K_r" value="-389.3"/>
        <config key="engine" value="pump"/>
      </instance>
    </plugin>
  </extension>

  <default>
    <default class="seawing">
      <default class="hull">
        <!-- Drawn only: the hull's physics is its <inertial> and the plugin. -->
        <geom type="ellipsoid" rgba="0.9 0.9 0.92 0.45" group="1" contype="0" conaffinity="0" mass="0"/>
        <default class="wing">
          <geom type="box" rgba="0.85 0.3 0.1 1" group="2" contype="0" conaffinity="0" mass="0"/>
        </default>
      </default>
      <default class="battery">
        <geom type="cylinder" size="0.07 0.15" rgba="0.25 0.25 0.3 1" group="1" contype="0"
              conaffinity="0" mass="0" euler="0 1.5707963267948966 0"/>
        <default class="battery_slide">
          <joint type="slide" axis="1 0 0" damping="0" armature="0" frictionloss="0" limited="true"/>
        </default>
        <default class="battery_roll">
          <joint type="hinge" axis="1 0 0" damping="0" armature="0" frictionloss="0" limited="true"/>
        </default>
      </default>
      <default class="drive">
        <!-- Force [N] on the slide, torque [N m] on the hinge: the steady motions need a
             feed-forward hold (docs/glider.md, "Seawing"), which a position servo cannot give.
             Limits twice the battery's weight, 2 m g = 215.82 N, and its moment about the
             axis, 2 m g R = 3.02148 N m (ours, an estimate: README.md, "Ours"). -->
        <motor gear="1" ctrllimited="true"/>
        <default class="slide_drive">
          <motor ctrlrange="-215.82 215.82"/>
        </default>
        <default class="roll_drive">
          <motor ctrlrange="-3.02148 3.02148"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hull" childclass="seawing">
      <freejoint name="hull"/>
      <plugin instance="hull_hydro"/>
      <!-- Table 1's static block: 54.28 kg at r_s = (-0.0814, 0, 0.0032) m, inertia
           diag(0.60, 15.27, 15.32) kg m^2 about its centre of mass. -->
      <inertial pos="-0.0814 0 0.0032" mass="54.28" diaginertia="0.6 15.27 15.32"/>
      <!-- 1.99 m long, 0.22 m across (README.md: drawn only, and the box the battery moves in). -->
      <geom name="hull" class="hull" size="0.995 0.11 0.11"/>
      <geom name="wing_port" class="wing" pos="-0.1 -0.38 0" size="0.08 0.28 0.004"/>
      <geom name="wing_starboard" class="wing" pos="-0.1 0.38 0" size="0.08 0.28 0.004"/>
      <geom name="fin" class="wing" pos="-0.85 0 -0.17" size="0.08 0.004 0.07"/>
      <!-- The engine at the centre of buoyancy: Zhang's net buoyancy m_b sits at r_b = 0. -->
      <site name="engine" pos="0 0 0" size="0.03" rgba="0.1 0.5 0.9 1" group="3"/>
      <camera name="chase" pos="-0.3 -5.5 0.8" xyaxes="1 0 0 0 0.14 1" mode="track"/>
      <body name="battery" pos="0 0 0">
        <!-- Table 1's movable block: 11 kg, its centre of mass R = 0.014 m from the long axis
             (below it at gamma = 0); inertia about it diag(0.02, 0.17, 0.17) kg m^2
             (README.md, "The battery": Table 1's e2 value is no rigid body's). -->
        <inertial pos="0 0 0.014" mass="11" diaginertia="0.02 0.17 0.17"/>
        <joint name="battery_slide" class="battery_slide" range="-0.1 0.55"/>
        <joint name="battery_roll" class="battery_roll" range="-1.5707963267948966 1.5707963267948966"/>
        <geom name="battery" class="battery" pos="0 0 0.014"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="slide_drive" class="slide_drive" joint="battery_slide"/>
    <motor name="roll_drive" class="roll_drive" joint="battery_roll"/>
    <!-- The engine: ctrl = dV-dot [m^3/s] within +-1e-5, act = dV within +-5e-4 m^3 (about
         +-0.51 kg; ours, README.md); gain 0: the plugin reads its act. -->
    <general name="pump" site="engine" dyntype="integrator" gaintype="fixed" gainprm="0"
             biastype="none" ctrllimited="true" ctrlrange="-1e-05 1e-05"
             actlimited="true" actrange="-0.0005 0.0005"/>
  </actuator>

  <keyframe>
    <!-- home: neutral (dV = 0) at rest and level (quaternion (0, 1, 0, 0)), the battery at
         r_rx = 54.28 * 0.0814 / 11 = 0.401672 m and gamma = 0, where the centre of gravity is
         straight below the centre of buoyancy: no moment, no force along the slide, no torque
         about the hinge (ctrl 0). An exact equilibrium (tests/test_models.py). -->
    <key name="home" qpos="0 0 0 0 1 0 0 0.401672 0" qvel="0 0 0 0 0 0 0 0" act="0" ctrl="0 0 0"/>
  </keyframe>
</mujoco>
