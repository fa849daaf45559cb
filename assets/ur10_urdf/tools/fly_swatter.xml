<!--
  A fly swatter: a rigid handle clamped at the flange, a flexible shaft and a flat blade. The
  blade and shaft slap the board (sound from blade-board and shaft-board contacts).

  Frame: the flange (tool0), z out of the flange. The mount turns the swatter about z so that
  its local x (the blade's face normal) is vertical at the swatting home pose; local y, the axis
  the shaft bends about, is then parallel to the shoulder axis, so the blade whips in the swing.
  Flexibility: five 50 mm shaft segments and the blade joined by hinges with stiffness and
  damping (first bending mode near 4 Hz, decaying over a few oscillations, as a plastic
  swatter's). The flexible part is long and the rigid grip short because the action space's
  shoulder travel after the first contact varies by a factor of three (1.125 v^2 / a, from 0.4
  to 1.15 rad): the shaft must bend to absorb it, as the real swatter did. Collision class 1 bit on the board side: blade and shaft have
  conaffinity 1, so they touch the work cell and nothing else.
  Contacts are critically damped (solref damping ratio 1): a polypropylene blade slapping
  plywood barely rebounds by itself (it bounces through its flexible shaft), and with the
  underdamped default the pinned blade chattered on the board at 40-90 Hz long after the arm had
  stopped, a solver artefact that would have sounded as hundreds of taps.
  Sizes: grip 0.10 m x 8 mm radius (ABS), shaft 0.25 m x 4 mm; blade 0.11 x 0.10 m, 1.5 mm polypropylene
  (about 15 g).
-->
<mujoco model="fly_swatter">
  <compiler angle="radian"/>
  <default>
    <default class="swatter_hinge">
      <joint type="hinge" axis="0 1 0" stiffness="1.0" damping="0.003" armature="2e-5" range="-1.2 1.2" limited="true"/>
    </default>
    <default class="swatter_shaft">
      <geom type="capsule" size="0.004" contype="0" conaffinity="1" condim="3" friction="0.5 0.005 0.0001"
            solref="0.004 1" solimp="0.95 0.99 0.001" density="1000" rgba="0.1 0.6 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <body name="swatter" euler="0 0 2.435">
      <geom name="swatter_handle" type="capsule" fromto="0 0 0.01 0 0 0.10" size="0.008"
            contype="0" conaffinity="1" condim="3" friction="0.5 0.005 0.0001" solref="0.004 1" density="1050" rgba="0.1 0.3 0.8 1"/>
      <body name="swatter_shaft0" pos="0 0 0.105">
        <joint name="swatter_bend0" class="swatter_hinge"/>
        <geom class="swatter_shaft" fromto="0 0 0 0 0 0.05"/>
        <body name="swatter_shaft1" pos="0 0 0.05">
          <joint name="swatter_bend1" class="swatter_hinge"/>
          <geom class="swatter_shaft" fromto="0 0 0 0 0 0.05"/>
          <body name="swatter_shaft2" pos="0 0 0.05">
            <joint name="swatter_bend2" class="swatter_hinge"/>
            <geom class="swatter_shaft" fromto="0 0 0 0 0 0.05"/>
            <body name="swatter_shaft3" pos="0 0 0.05">
              <joint name="swatter_bend3" class="swatter_hinge"/>
              <geom class="swatter_shaft" fromto="0 0 0 0 0 0.05"/>
              <body name="swatter_shaft4" pos="0 0 0.05">
                <joint name="swatter_bend4" class="swatter_hinge"/>
                <geom class="swatter_shaft" fromto="0 0 0 0 0 0.05"/>
                <!-- The blade's frame is at its centre, where the sound model's plate is centred
                     (sound/swatting.toml); its hinge is at its root, 55 mm below. With the frame
                     at the root, strikes at the root rang the plate's centre: the loudest of 400
                     random swats peaked 13 dB higher than it does now
                     (`cargo run --release -p aurl-sim --example levels -- 400`). -->
                <body name="swatter_blade" pos="0 0 0.105">
                  <joint name="swatter_bend5" class="swatter_hinge" pos="0 0 -0.055"/>
                  <geom name="swatter_blade" type="box" size="0.00075 0.05 0.055" mass="0.015"
                        contype="0" conaffinity="1" condim="3" friction="0.5 0.005 0.0001" solref="0.004 1"
                        solimp="0.95 0.99 0.001" rgba="0.1 0.7 0.3 1"/>
                  <site name="swatter_tip" pos="0 0 0.055" size="0.004"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
