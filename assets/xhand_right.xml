<!--
  Robotera XHand (right), 12 actuated DoF, modelled from primitives on a 6-DoF position-controlled wrist.

  Joint names, origins, axes and ranges follow shared/specs/xhand.md (from the public URDF). Link geometry
  beyond the joint origins is unknown, so phalanges are capsules sized from the joint spacing: proximal
  0.056 m, the last link (middle+distal) 0.045 m, radius 0.008 m. The palm is a box spanning the finger roots.

  The wrist stands in for the arm: three slides (world x, y, z) and three hinges composed in the moving frame:
  yaw about z, pitch about -x (positive tilts the fingers down), roll about the forward axis y on a fixed base. Its flange frame is chosen so that with all wrist
  joints at zero the palm faces down (world -z) with the fingers pointing forward (world +y) and the thumb
  on the left (world -x). The palm is mounted on the flange rotated 4.71239 rad about z, 0.025 m out (spec).

  The hand is held by the arm, so every hand body has gravcomp="1" (the arm's controller carries its
  weight); objects are held by contact and friction only.
-->
<mujoco model="xhand_right">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="xhand">
      <joint damping="0.05" armature="0.002" frictionloss="0.01"/>
      <!-- condim 4 (torsional friction) and friction 1.2 on fingers: needed with elliptic cones and
           impratio 10 to hold a 0.35 kg can through a lift and carry (DESIGN.md measurement). -->
      <geom type="capsule" condim="4" friction="1.2 0.02 0.001" solref="0.005 1" solimp="0.95 0.99 0.001"
            rgba="0.85 0.85 0.88 1" group="0" contype="2" conaffinity="1" density="1200"/>
      <!-- Finger position servos. URDF effort is 10 N m; a servo at 2.5 N m per joint already gives
           ~40 N at a 6 cm lever, far more than a 0.35 kg drink needs, and keeps contacts stable. -->
      <position kp="4" kv="0.15" forcerange="-2.5 2.5" inheritrange="1"/>
      <default class="finger_skin">
        <geom rgba="0.18 0.18 0.2 1"/>
      </default>
    </default>
    <default class="wrist">
      <joint damping="1" armature="0.05"/>
    </default>
  </default>

  <worldbody>
    <body name="wrist_base" pos="0 0 0">
      <body name="wrist" gravcomp="1">
        <joint name="wrist_x" class="wrist" type="slide" axis="1 0 0" range="-0.45 0.45"/>
        <joint name="wrist_y" class="wrist" type="slide" axis="0 1 0" range="-0.45 0.45"/>
        <joint name="wrist_z" class="wrist" type="slide" axis="0 0 1" range="-0.35 0.25"/>
        <joint name="wrist_yaw" class="wrist" type="hinge" axis="0 0 1" range="-3.1 3.1"/>
        <joint name="wrist_pitch" class="wrist" type="hinge" axis="-1 0 0" range="-0.6 1.6"/>
        <joint name="wrist_roll" class="wrist" type="hinge" axis="0 1 0" range="-1.8 1.8"/>
        <geom name="flange_vis" type="cylinder" size="0.035 0.012" pos="0 -0.012 0" euler="1.5708 0 0"
              rgba="0.3 0.3 0.33 1" contype="0" conaffinity="0" density="0"/>
        <body name="flange" xyaxes="0 0 1 1 0 0" gravcomp="1">
          <body name="palm" childclass="xhand" pos="0 0 0.025" euler="0 0 4.71239" gravcomp="1">
            <!-- Palm shell: box spanning the finger roots (x -0.045..0.035, z 0..0.1), 3 cm thick. -->
            <geom name="palm" type="box" size="0.042 0.013 0.05" pos="-0.005 0.006 0.05" density="900"/>
            <geom name="palm_pad" class="finger_skin" type="box" size="0.038 0.003 0.042"
                  pos="-0.005 -0.0085 0.055" density="900"/>
            <site name="grasp_site" pos="-0.004 -0.05 0.075" size="0.006" rgba="1 0 0 0.3" group="4"/>
            <site name="palm_site" pos="-0.005 -0.01 0.06" size="0.006" rgba="0 1 0 0.3" group="4"/>

            <!-- Thumb: opposition (0..1.83) then two flexion joints. -->
            <body name="thumb_bend_link" pos="0.0228 -0.0095 0.0305" gravcomp="1">
              <joint name="thumb_joint0" axis="0 0 -1" range="0 1.83"/>
              <geom name="thumb_base" type="capsule" fromto="0 0 0 0.0286 0.0083 0.0018" size="0.009"/>
              <body name="thumb_rota_link1" pos="0.0286 0.0083 0.0018" euler="0.2618 0 0.0407" gravcomp="1">
                <joint name="thumb_joint1" axis="0 -1 0" range="-1.05 1.57"/>
                <geom name="thumb_proximal" fromto="0 0 0 0.0553 0 0" size="0.0085"/>
                <body name="thumb_rota_link2" pos="0.0553 0 0" gravcomp="1">
                  <joint name="thumb_joint2" axis="0 -1 0" range="-0.175 1.83"/>
                  <geom name="thumb_distal" class="finger_skin" fromto="0 0 0 0.040 0 0" size="0.0085"/>
                  <site name="thumb_tip" pos="0.046 0 0" size="0.004" group="4"/>
                </body>
              </body>
            </body>

            <!-- Index: abduction then two flexion joints. -->
            <body name="index_bend_link" pos="0.0265 -0.0065 0.0899" gravcomp="1">
              <joint name="index_joint0" axis="0 1 0" range="-0.175 0.175"/>
              <geom name="index_base" fromto="0 0 0 0 0 0.0178" size="0.0085"/>
              <body name="index_rota_link1" pos="0 0 0.0178" gravcomp="1">
                <joint name="index_joint1" axis="1 0 0" range="0 1.92"/>
                <geom name="index_proximal" fromto="0 0 0 0 0 0.0558" size="0.008"/>
                <body name="index_rota_link2" pos="0 0 0.0558" gravcomp="1">
                  <joint name="index_joint2" axis="1 0 0" range="0 1.92"/>
                  <geom name="index_distal" class="finger_skin" fromto="0 0 0 0 0 0.045" size="0.008"/>
                  <site name="index_tip" pos="0 0 0.051" size="0.004" group="4"/>
                </body>
              </body>
            </body>

            <!-- Middle, ring, pinky: two flexion joints each. -->
            <body name="mid_link1" pos="0.004 -0.0065 0.1082" gravcomp="1">
              <joint name="middle_joint0" axis="1 0 0" range="0 1.92"/>
              <geom name="middle_proximal" fromto="0 0 0 0 0 0.0558" size="0.008"/>
              <body name="mid_link2" pos="0 0 0.0558" gravcomp="1">
                <joint name="middle_joint1" axis="1 0 0" range="0 1.92"/>
                <geom name="middle_distal" class="finger_skin" fromto="0 0 0 0 0 0.045" size="0.008"/>
                <site name="middle_tip" pos="0 0 0.051" size="0.004" group="4"/>
              </body>
            </body>
            <body name="ring_link1" pos="-0.016 -0.0065 0.1052" gravcomp="1">
              <joint name="ring_joint0" axis="1 0 0" range="0 1.92"/>
              <geom name="ring_proximal" fromto="0 0 0 0 0 0.0558" size="0.008"/>
              <body name="ring_link2" pos="0 0 0.0558" gravcomp="1">
                <joint name="ring_joint1" axis="1 0 0" range="0 1.92"/>
                <geom name="ring_distal" class="finger_skin" fromto="0 0 0 0 0 0.045" size="0.008"/>
                <site name="ring_tip" pos="0 0 0.051" size="0.004" group="4"/>
              </body>
            </body>
            <body name="pinky_link1" pos="-0.036 -0.0065 0.1022" gravcomp="1">
              <joint name="pinky_joint0" axis="1 0 0" range="0 1.92"/>
              <geom name="pinky_proximal" fromto="0 0 0 0 0 0.0558" size="0.0075"/>
              <body name="pinky_link2" pos="0 0 0.0558" gravcomp="1">
                <joint name="pinky_joint1" axis="1 0 0" range="0 1.92"/>
                <geom name="pinky_distal" class="finger_skin" fromto="0 0 0 0 0 0.04" size="0.0075"/>
                <site name="pinky_tip" pos="0 0 0.046" size="0.004" group="4"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Collision bits: hand geoms are contype 2 / conaffinity 1, the world and objects contype 1 /
       conaffinity 3. Hand-object and hand-table contacts are generated; hand self-contacts are not (the
       fingers are position-servoed within their ranges and never need to push on each other, and the
       self-contact pairs would cost more than the whole grasp). -->
  <contact>
    <!-- Adjacent-link and palm/finger-root contacts are excluded: they touch by construction. -->
    <exclude body1="palm" body2="thumb_bend_link"/>
    <exclude body1="palm" body2="thumb_rota_link1"/>
    <exclude body1="palm" body2="index_bend_link"/>
    <exclude body1="palm" body2="index_rota_link1"/>
    <exclude body1="palm" body2="mid_link1"/>
    <exclude body1="palm" body2="ring_link1"/>
    <exclude body1="palm" body2="pinky_link1"/>
    <exclude body1="index_bend_link" body2="mid_link1"/>
    <exclude body1="index_rota_link1" body2="mid_link1"/>
    <exclude body1="mid_link1" body2="ring_link1"/>
    <exclude body1="ring_link1" body2="pinky_link1"/>
  </contact>

  <actuator>
    <position name="act_wrist_x" joint="wrist_x" kp="3000" kv="120" forcerange="-150 150" inheritrange="1"/>
    <position name="act_wrist_y" joint="wrist_y" kp="3000" kv="120" forcerange="-150 150" inheritrange="1"/>
    <position name="act_wrist_z" joint="wrist_z" kp="3000" kv="120" forcerange="-150 150" inheritrange="1"/>
    <position name="act_wrist_yaw" joint="wrist_yaw" kp="150" kv="8" forcerange="-40 40" inheritrange="1"/>
    <position name="act_wrist_pitch" joint="wrist_pitch" kp="150" kv="8" forcerange="-40 40" inheritrange="1"/>
    <position name="act_wrist_roll" joint="wrist_roll" kp="150" kv="8" forcerange="-40 40" inheritrange="1"/>
    <position name="act_thumb_joint0" class="xhand" joint="thumb_joint0"/>
    <position name="act_thumb_joint1" class="xhand" joint="thumb_joint1"/>
    <position name="act_thumb_joint2" class="xhand" joint="thumb_joint2"/>
    <position name="act_index_joint0" class="xhand" joint="index_joint0"/>
    <position name="act_index_joint1" class="xhand" joint="index_joint1"/>
    <position name="act_index_joint2" class="xhand" joint="index_joint2"/>
    <position name="act_middle_joint0" class="xhand" joint="middle_joint0"/>
    <position name="act_middle_joint1" class="xhand" joint="middle_joint1"/>
    <position name="act_ring_joint0" class="xhand" joint="ring_joint0"/>
    <position name="act_ring_joint1" class="xhand" joint="ring_joint1"/>
    <position name="act_pinky_joint0" class="xhand" joint="pinky_joint0"/>
    <position name="act_pinky_joint1" class="xhand" joint="pinky_joint1"/>
  </actuator>
</mujoco>
