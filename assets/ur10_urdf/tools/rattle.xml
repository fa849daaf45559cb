<!--
  A baby rattle held by its handle at the tool flange: a closed plastic shell with loose beads
  inside. The bead-shell collisions are the sound.

  Frame: the flange (tool0), z out of the flange. Collision classes (contype/conaffinity bits):
  2 = the shell's inner walls, touched by the beads (conaffinity 2); 4 = the beads, which touch
  each other too (conaffinity 2 | 4). Without bead-bead contacts the beads passed through each
  other, gathered where the shell's floor is lowest and struck together: over 50 random actions
  1032 of 2707 bead strikes coincided with another's within 0.2 ms and 1 mm, none of 1736 do
  since (`cargo run --release --example fidelity -- 50 rattling`). Bead contacts are frictionless
  (condim 1): a real bead rolls, on the shell and on its neighbours, and rolling costs it almost
  nothing, while a bead on slide joints cannot roll, so sliding friction would glue it to the
  floor of the shell at the primitive's accelerations (below 0.4 g sideways).
  Sizes: handle 0.10 m x 0.012 m radius; head 0.07 x 0.07 x 0.06 m outside, walls 4 mm ABS
  (1050 kg/m^3); beads: 8 polypropylene balls of 5 mm radius (0.5 g each).
-->
<mujoco model="rattle">
  <compiler angle="radian"/>
  <default>
    <default class="rattle_wall">
      <geom type="box" contype="2" conaffinity="0" condim="1" friction="0.4 0.005 0.0001"
            solref="0.004 0.8" solimp="0.95 0.99 0.001" density="0" rgba="0 0 0 0"/>
    </default>
    <default class="rattle_look">
      <geom type="box" contype="0" conaffinity="0" density="1050" rgba="0.95 0.75 0.2 0.35"/>
    </default>
    <default class="rattle_bead">
      <geom type="sphere" size="0.005" mass="0.0005" contype="4" conaffinity="6" condim="1"
            friction="0.4 0.005 0.0001" solref="0.004 0.8" solimp="0.95 0.99 0.001" rgba="0.9 0.2 0.2 1"/>
      <joint type="slide" damping="0.0005" armature="0"/>
    </default>
  </default>
  <worldbody>
    <body name="rattle">
      <geom name="rattle_handle" type="capsule" fromto="0 0 0.005 0 0 0.10" size="0.012"
            contype="0" conaffinity="0" density="1050" rgba="0.2 0.5 0.9 1"/>
      <body name="rattle_shell" pos="0 0 0.135">
        <!-- Inner cavity 0.062 x 0.062 x 0.052 m. Each wall collides as a box 8 mm thick, grown
             outward from the inner face, so that a fast bead cannot pass through it in one step;
             the visible shell is 4 mm. -->
        <geom name="rattle_wall_xp" class="rattle_wall" pos=" 0.035 0 0" size="0.004 0.035 0.030"/>
        <geom name="rattle_wall_xn" class="rattle_wall" pos="-0.035 0 0" size="0.004 0.035 0.030"/>
        <geom name="rattle_wall_yp" class="rattle_wall" pos="0  0.035 0" size="0.031 0.004 0.030"/>
        <geom name="rattle_wall_yn" class="rattle_wall" pos="0 -0.035 0" size="0.031 0.004 0.030"/>
        <geom name="rattle_wall_zp" class="rattle_wall" pos="0 0  0.030" size="0.031 0.031 0.004"/>
        <geom name="rattle_wall_zn" class="rattle_wall" pos="0 0 -0.030" size="0.031 0.031 0.004"/>
        <geom class="rattle_look" pos=" 0.033 0 0" size="0.002 0.035 0.030"/>
        <geom class="rattle_look" pos="-0.033 0 0" size="0.002 0.035 0.030"/>
        <geom class="rattle_look" pos="0  0.033 0" size="0.031 0.002 0.030"/>
        <geom class="rattle_look" pos="0 -0.033 0" size="0.031 0.002 0.030"/>
        <geom class="rattle_look" pos="0 0  0.028" size="0.031 0.031 0.002"/>
        <geom class="rattle_look" pos="0 0 -0.028" size="0.031 0.031 0.002"/>
        <site name="mic_rattle" pos="0.035 0 0" size="0.006" rgba="0.1 0.9 0.1 1"/>
      </body>
      <!-- Beads move on three slide joints each (a sphere's spin makes no sound), relative to the
           handle, so they live in the arm's tree: MuJoCo allows free joints on world children only.
           They start on a grid inside the cavity; each reset jitters them (sim/src/scene.rs). -->
      <body childclass="rattle_bead" name="rattle_bead0" pos="-0.012 -0.012 0.125"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead1" pos=" 0.012 -0.012 0.125"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead2" pos="-0.012  0.012 0.125"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead3" pos=" 0.012  0.012 0.125"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead4" pos="-0.012 -0.012 0.145"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead5" pos=" 0.012 -0.012 0.145"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead6" pos="-0.012  0.012 0.145"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
      <body childclass="rattle_bead" name="rattle_bead7" pos=" 0.012  0.012 0.145"><joint axis="1 0 0"/><joint axis="0 1 0"/><joint axis="0 0 1"/><geom class="rattle_bead"/></body>
    </body>
  </worldbody>
</mujoco>
