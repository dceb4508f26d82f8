<!--
  Underwater vehicle with an internal moving mass (Woolsey & Leonard, "Moving Mass Control for
  Underwater Vehicles", ACC 2002), the paper's Section 5 example.

  The physics is all here: the hull's hydrodynamics (added inertia in the mass matrix, the
  Kirchhoff/Munk velocity terms, buoyancy) come from the engine plugin movingmass.hydrodynamics
  instanced on the hull below. Plain MuJoCo runs this file correctly once that plugin's library
  is loaded (mjplugin/README.md, "Loading"); without it MuJoCo refuses the file.

  Every number is VehicleParams() (src/movingmass/params.py) and is checked against it when the
  model is loaded through movingmass.mujoco.model.load_model (a mismatch is a ValueError naming
  the field); movingmass.mujoco.model.build_spec patches this file from any VehicleParams and
  chooses the hydrodynamics backend (plugin, or the Python callback). See README.md.
-->
<mujoco model="movingmass">
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4 at 1 ms: the step the cross-validation uses (docs/validation.md). MuJoCo's own fluid
       model stays off (density = viscosity = 0); gravity is g = 9.81 m/s^2 down. Contacts are
       off: the vehicle alone has nothing to touch (its geoms are one body), and MuJoCo's
       collision stage would otherwise cost ~8 % of every step finding that out; scene.xml
       turns them on for the hull against the seabed. -->
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>

  <extension>
    <!-- Hydrodynamics of the hull: seawater, the ellipsoid's displaced volume and centre of
         buoyancy (the body origin), Lamb's added inertia of the prolate spheroid about the body
         origin as the 21 numbers of its upper triangle, (Omega, v) order (params.theta). -->
    <plugin plugin="movingmass.hydrodynamics">
      <instance name="hull_hydro">
        <config key="density" value="1025.0"/>
        <config key="volume" value="0.07068583470577035"/>
        <config key="centre" value="0.0 0.0 0.0"/>
        <config key="added_inertia" value="5.932636172039159 0.0 0.0 0.0 0.0 0.0
                                           5.932636172039159 0.0 0.0 0.0 0.0
                                           0.0 0.0 0.0 0.0
                                           64.79184150465152 0.0 0.0
                                           64.79184150465152 0.0
                                           4.2835050465379085"/>
      </instance>
    </plugin>
  </extension>

  <default>
    <default class="movingmass">
      <default class="hull">
        <!-- Translucent so the moving mass can be seen; collides with the scene. -->
        <geom type="ellipsoid" rgba="0.95 0.75 0.2 0.3" group="1" contype="1" conaffinity="1"
              condim="3" friction="0.5 0.005 0.0001"/>
        <default class="hull_marker">
          <!-- Visual stripe from the centre to 0.9 a3 along the body 3-axis (the nose is +e3),
               seen through the translucent hull: no mass, no contacts. -->
          <geom type="capsule" size="0.004" rgba="0.1 0.1 0.1 1" group="2" contype="0"
                conaffinity="0" mass="0"/>
        </default>
      </default>
      <default class="slider">
        <!-- Ranges keep the point mass inside the hull: the box of half-widths a_i/sqrt(3), the
             largest box inscribed in the ellipsoid. No damping, armature or friction: the
             paper's point mass slides freely. -->
        <joint type="slide" damping="0" armature="0" frictionloss="0" limited="true"/>
      </default>
      <default class="mass">
        <!-- Visual only (the physics is the <inertial> of body "mass"): a lead sphere of 10 kg
             would have a radius of 6 cm; drawn smaller so it stays inside the hull. -->
        <geom type="sphere" size="0.035" rgba="0.75 0.1 0.1 1" group="1" contype="0"
              conaffinity="0" mass="0"/>
      </default>
      <default class="servo">
        <!-- Force actuators: actuator force = ctrl = u_int [N] along the slide (body axis).
             Unlimited here for validation; tasks set realistic limits. -->
        <motor gear="1" ctrllimited="false"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hull" childclass="movingmass">
      <freejoint name="hull"/>
      <plugin instance="hull_hydro"/>
      <!-- Hull mass m_b = rho V - mbar = 1025 * 4/3 pi 0.15^2 0.75 - 10 kg (neutral buoyancy),
           CG r_g = 0; inertia of a uniform solid ellipsoid about its CG minus 1e-6 kg m^2 per
           axis, which the mass body carries instead (MuJoCo needs a non-zero inertia on a
           moving body; the total is the paper's). -->
      <inertial pos="0 0 0" mass="62.45298057341461"
                diaginertia="7.306997727089509 7.306997727089509 0.5620758251607314"/>
      <!-- Hull ellipsoid: semi-axes (0.15, 0.15, 0.75) m, centred on the body origin (= centre of
           buoyancy, hull_centre = 0). -->
      <geom name="hull" class="hull" size="0.15 0.15 0.75" pos="0 0 0"/>
      <geom name="nose_marker" class="hull_marker" pos="0 0 0.3375" size="0.004 0.3375"/>
      <camera name="chase" pos="2.5 0 0" xyaxes="0 1 0 0 0 1" mode="track"/>
      <body name="mass" pos="0 0 0">
        <!-- Point mass mbar = 10 kg at the slider position r_mbar; inertia 1e-6 kg m^2 (see above). -->
        <inertial pos="0 0 0" mass="10" diaginertia="1e-06 1e-06 1e-06"/>
        <joint name="mass_x" class="slider" axis="1 0 0" range="-0.08660254037844387 0.08660254037844387"/>
        <joint name="mass_y" class="slider" axis="0 1 0" range="-0.08660254037844387 0.08660254037844387"/>
        <joint name="mass_z" class="slider" axis="0 0 1" range="-0.43301270189221935 0.43301270189221935"/>
        <geom name="mass" class="mass"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="u_x" class="servo" joint="mass_x"/>
    <motor name="u_y" class="servo" joint="mass_y"/>
    <motor name="u_z" class="servo" joint="mass_z"/>
  </actuator>


  <keyframe>
    <!-- Equilibrium (9) of the default example: body 3-axis down (quaternion (0, 1, 0, 0)),
         descending at v3 = 0.5 m/s (world velocity (0, 0, -0.5)), mass at gamma e3 with
         gamma = 0.3 m, held there by u_int = -k3 gamma e3 = -mbar g e3 = -98.1 N. -->
    <key name="home" qpos="0 0 0 0 1 0 0 0 0 0.3" qvel="0 0 -0.5 0 0 0 0 0 0"
         ctrl="0 0 -98.10000000000001"/>
  </keyframe>
</mujoco>
