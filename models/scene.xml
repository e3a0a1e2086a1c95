<!--
  Scene for the two-link flexible-joint robot of flexjoint.xml: floor, lights and
  cameras. The shoulder is 2.2 m above the floor and the arm reaches 2 m, so the
  workspace is the disc of radius 2 m about (0, 0, 2.2) in the x-z plane; the camera
  "side" looks at it along +y and frames all of it (for any aspect ratio from 4:3 to 16:9).
-->
<mujoco model="flexjoint scene">
  <include file="flexjoint.xml"/>

  <statistic center="0 0 2.2" extent="2.4"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="90" elevation="-10" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
      height="3072"/>
    <texture name="groundplane" type="2d" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5" reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="key" pos="0 -3 6" dir="0 0.45 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" contype="0" conaffinity="0"/>
    <camera name="side" pos="0 -5.6 2.2" xyaxes="1 0 0 0 0 1" fovy="45"/>
    <camera name="oblique" pos="3.6 -4.8 3.4" xyaxes="0.8 0.6 0 -0.12 0.16 0.98" fovy="45"/>
  </worldbody>
</mujoco>
