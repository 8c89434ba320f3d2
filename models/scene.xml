<mujoco model="hydro3dof scene">
  <include file="hydro3dof.xml"/>

  <statistic center="0.25 0 0.7" extent="1.0"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="135" elevation="-20" offwidth="1920" offheight="1080"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.5 -1 2.5" dir="-0.2 0.4 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="0" conaffinity="0"/>
    <camera name="front" pos="0.35 -1.9 0.95" xyaxes="1 0 0 0 0.12 1"/>
    <camera name="side" pos="1.9 0.35 0.95" xyaxes="0 1 0 -0.12 0 1"/>
    <!-- on the cylinder's side (+y) of the arm's plane, so link 2 does not hide it -->
    <camera name="iso" pos="1.35 1.2 1.4" xyaxes="-0.737 0.676 0 -0.234 -0.255 0.938"/>
  </worldbody>
</mujoco>
