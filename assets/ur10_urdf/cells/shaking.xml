<!--
  Work cell for shaking: the UR10 on its stand, nothing to strike; the microphone is on the tool.
  World frame: origin at the robot's base, z up; the floor is 0.9 m below.
-->
<mujoco model="shaking">
  <compiler angle="radian"/>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 -0.9" size="3 3 0.1" contype="1" conaffinity="0" rgba="0.5 0.5 0.5 1"/>
    <geom name="stand" type="box" pos="0 0 -0.45" size="0.15 0.15 0.45" contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"/>
    <body name="ur10_mount"/>
  </worldbody>
</mujoco>
