<!--
  A soft ball on a rope, hanging from the flange, for both striking tasks. The ball (and the
  rope, when it drags) hit the box top or the vertical board.

  The rope is a chain of capsules joined by ball joints rather than MuJoCo's cable plugin: the
  chain needs no plugin library at run time, its six segments cost little, and bending
  stiffness is negligible for a braided cord anyway. A chain of rigid links is as stiff pushed
  along its length as pulled, and a cord is not: it only pulls. So the ball hangs from the last
  segment on a slide along the rope with a one-sided limit, free to come up toward the rope's
  end (the cord slackens) and held at the rope's length. Without it the box pushing the ball
  back along a taut rope met the arm's inertia through the chain, and the ball's impulse on the
  box was up to 40 times the 2 m v that a 40 g ball can exchange (p90 6.2 on the box top, 1.6
  on the vertical board); since, against the 2 m* v of the mass each strike met, p90 1.05 and
  0.66 (`cargo run --release --example fidelity -- 100 striking-horizontal
  striking-vertical`). Rope-rope contacts are off (contype 0);
  rope and ball touch only the work cell (conaffinity 1).
  Sizes: 6 segments of 50 mm, 3 mm radius braided cord (about 4 g each); the ball is a 70 mm
  foam ball of 40 g, made soft by its contact parameters (a 10 ms time constant gives a
  contact lasting several milliseconds, as a foam ball's does).
-->
<mujoco model="rope_ball">
  <compiler angle="radian"/>
  <default>
    <default class="rope_joint">
      <joint type="ball" damping="0.0004" armature="2e-5"/>
    </default>
    <default class="rope_segment">
      <geom type="capsule" size="0.003" fromto="0 0 0 0 0 -0.05" mass="0.004" contype="0" conaffinity="1"
            condim="3" friction="0.6 0.005 0.0001" solref="0.006 0.7" solimp="0.9 0.99 0.001" rgba="0.85 0.85 0.8 1"/>
    </default>
  </default>
  <worldbody>
    <body name="rope_mount">
      <geom name="rope_clamp" type="cylinder" pos="0 0 0.01" size="0.02 0.01" contype="0" conaffinity="0" density="1200" rgba="0.3 0.3 0.3 1"/>
      <!-- The rope hangs along -z of its own frame; the reset turns the first joint so that it
           hangs along gravity, whatever the flange's orientation. -->
      <body name="rope0" pos="0 0 0.02"><joint name="rope_j0" class="rope_joint"/><geom class="rope_segment"/>
      <body name="rope1" pos="0 0 -0.05"><joint name="rope_j1" class="rope_joint"/><geom class="rope_segment"/>
      <body name="rope2" pos="0 0 -0.05"><joint name="rope_j2" class="rope_joint"/><geom class="rope_segment"/>
      <body name="rope3" pos="0 0 -0.05"><joint name="rope_j3" class="rope_joint"/><geom class="rope_segment"/>
      <body name="rope4" pos="0 0 -0.05"><joint name="rope_j4" class="rope_joint"/><geom class="rope_segment"/>
      <body name="rope5" pos="0 0 -0.05"><joint name="rope_j5" class="rope_joint"/><geom class="rope_segment"/>
        <body name="ball" pos="0 0 -0.085">
          <!-- The rope's slack: the ball may come up to 5 cm toward the rope's end, never go
               farther than the rope's length (the limit). See the head comment. -->
          <joint name="rope_j6" type="slide" axis="0 0 1" range="0 0.05" limited="true" damping="0.0004" armature="0"/>
          <geom name="ball" type="sphere" size="0.035" mass="0.04" contype="0" conaffinity="1" condim="3"
                friction="0.8 0.005 0.0001" solref="0.01 0.6" solimp="0.9 0.99 0.002" rgba="0.9 0.3 0.1 1"/>
        </body>
      </body></body></body></body></body></body>
    </body>
  </worldbody>
</mujoco>
