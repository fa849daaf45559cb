<!--
  A tambourine held by its rim at the tool flange: a wooden frame ring (radius 0.10 m, depth
  45 mm) with four slots, each holding a pair of brass jingles free to slide on their pin.
  Jingle-jingle and jingle-slot collisions are the sound.

  Frame: the flange (tool0), z out of the flange. The tambourine is clamped by its rim with its
  head facing out of the flange: its axis (local x of tambourine_frame), and so the jingles'
  pins, run near the flange's z, and the mount turns it about z so that it hangs below the
  flange. The jingles clash at every reversal of the swing only where the swing's acceleration
  along the pins (a r cos, r = 0.66 m from the elbow) beats gravity's (g sin of the pins' tilt),
  and the pins tilt with the elbow by its travel, up to v^2 / a = 0.3 rad over the action space.
  So the mount tilts the tambourine 0.23 rad about the elbow's axis, to pins level 0.1 rad into
  the swing (0.10 up at home, 0.20 down at 0.3 rad), with 0.86 of the swing along them
  (`cargo run --release -p aurl-sim --example shake_geometry`). With the pins along the flange
  they pointed 0.13 down at home and 0.42 at 0.3 rad, with 0.72 of the swing along them: in 18
  of 100 random actions, the large slow swings, every jingle lay on its lower stop for the
  whole clip; none of 200 are silent since (`cargo run --release --example fidelity -- 200
  shaking`). A real tambourine's jingles also rattle across their pins, which these slides
  cannot; pins vertical would never lift (the primitive's accelerations stay below g).
  Collision classes: 4 = slot stops (frame), touched by jingles (conaffinity 4); 8 = jingles,
  touching each other. Jingles: 45 mm brass discs (about 6 g), each pair's cupped discs colliding
  as 3 mm square plates (box-box is MuJoCo's cheap pair; a thinner plate lets a fast disc pass
  through its partner within one step), free to travel 3 mm along the pin between the slot's
  stops; joint limits keep the two discs of a pair in order even at the fastest shakes.
-->
<mujoco model="tambourine">
  <compiler angle="radian"/>
  <default>
    <default class="tamb_stop">
      <geom type="box" size="0.004 0.016 0.016" contype="4" conaffinity="0" condim="3"
            friction="0.3 0.005 0.0001" solref="0.004 0.6" solimp="0.95 0.99 0.001" density="700" rgba="0.55 0.35 0.15 1"/>
    </default>
    <default class="tamb_jingle">
      <geom type="box" size="0.0015 0.016 0.016" mass="0.006" contype="8" conaffinity="12" condim="3"
            friction="0.3 0.005 0.0001" solref="0.004 0.6" solimp="0.95 0.99 0.001" rgba="0.85 0.75 0.3 1"/>
      <joint type="slide" axis="1 0 0" limited="true" damping="0.02" armature="0"/>
    </default>
    <default class="tamb_ring">
      <geom type="box" size="0.0225 0.004 0.027" contype="0" conaffinity="0" density="700" rgba="0.6 0.4 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <body name="tambourine_mount" euler="0 0 2.435">
      <geom name="tambourine_clamp" type="box" pos="0 0 0.012" size="0.015 0.015 0.012" contype="0" conaffinity="0" density="1200" rgba="0.3 0.3 0.3 1"/>
      <body name="tambourine_frame" pos="-0.124 0 0.03" euler="0 -1.3408 0">
        <!-- The ring, in the local y-z plane: 12 staves around a 0.10 m radius. -->
        <geom class="tamb_ring" pos="0 0.1000 0.0000" euler="0 0 0"/>
        <geom class="tamb_ring" pos="0 0.0866 0.0500" euler="0.5236 0 0"/>
        <geom class="tamb_ring" pos="0 0.0500 0.0866" euler="1.0472 0 0"/>
        <geom class="tamb_ring" pos="0 0.0000 0.1000" euler="1.5708 0 0"/>
        <geom class="tamb_ring" pos="0 -0.0500 0.0866" euler="2.0944 0 0"/>
        <geom class="tamb_ring" pos="0 -0.0866 0.0500" euler="2.6180 0 0"/>
        <geom class="tamb_ring" pos="0 -0.1000 0.0000" euler="3.1416 0 0"/>
        <geom class="tamb_ring" pos="0 -0.0866 -0.0500" euler="3.6652 0 0"/>
        <geom class="tamb_ring" pos="0 -0.0500 -0.0866" euler="4.1888 0 0"/>
        <geom class="tamb_ring" pos="0 0.0000 -0.1000" euler="4.7124 0 0"/>
        <geom class="tamb_ring" pos="0 0.0500 -0.0866" euler="5.2360 0 0"/>
        <geom class="tamb_ring" pos="0 0.0866 -0.0500" euler="5.7596 0 0"/>
        <site name="mic_tambourine" pos="0 0 -0.104" size="0.006" rgba="0.1 0.9 0.1 1"/>
        <!-- Four slots at 45, 135, 225 and 315 degrees; stops above and below each jingle pair. -->
        <body name="tambourine_slot0" pos="0 0.0707 0.0707">
          <geom name="tambourine_stop0_top" class="tamb_stop" pos=" 0.010 0 0"/>
          <geom name="tambourine_stop0_bottom" class="tamb_stop" pos="-0.010 0 0"/>
          <body name="tambourine_jingle0a" pos=" 0.0015 0 0"><joint class="tamb_jingle" range="-0.0015 0.0035"/><geom class="tamb_jingle"/></body>
          <body name="tambourine_jingle0b" pos="-0.0015 0 0"><joint class="tamb_jingle" range="-0.0035 0.0015"/><geom class="tamb_jingle"/></body>
        </body>
        <body name="tambourine_slot1" pos="0 -0.0707 0.0707">
          <geom name="tambourine_stop1_top" class="tamb_stop" pos=" 0.010 0 0"/>
          <geom name="tambourine_stop1_bottom" class="tamb_stop" pos="-0.010 0 0"/>
          <body name="tambourine_jingle1a" pos=" 0.0015 0 0"><joint class="tamb_jingle" range="-0.0015 0.0035"/><geom class="tamb_jingle"/></body>
          <body name="tambourine_jingle1b" pos="-0.0015 0 0"><joint class="tamb_jingle" range="-0.0035 0.0015"/><geom class="tamb_jingle"/></body>
        </body>
        <body name="tambourine_slot2" pos="0 -0.0707 -0.0707">
          <geom name="tambourine_stop2_top" class="tamb_stop" pos=" 0.010 0 0"/>
          <geom name="tambourine_stop2_bottom" class="tamb_stop" pos="-0.010 0 0"/>
          <body name="tambourine_jingle2a" pos=" 0.0015 0 0"><joint class="tamb_jingle" range="-0.0015 0.0035"/><geom class="tamb_jingle"/></body>
          <body name="tambourine_jingle2b" pos="-0.0015 0 0"><joint class="tamb_jingle" range="-0.0035 0.0015"/><geom class="tamb_jingle"/></body>
        </body>
        <body name="tambourine_slot3" pos="0 0.0707 -0.0707">
          <geom name="tambourine_stop3_top" class="tamb_stop" pos=" 0.010 0 0"/>
          <geom name="tambourine_stop3_bottom" class="tamb_stop" pos="-0.010 0 0"/>
          <body name="tambourine_jingle3a" pos=" 0.0015 0 0"><joint class="tamb_jingle" range="-0.0015 0.0035"/><geom class="tamb_jingle"/></body>
          <body name="tambourine_jingle3b" pos="-0.0015 0 0"><joint class="tamb_jingle" range="-0.0035 0.0015"/><geom class="tamb_jingle"/></body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
