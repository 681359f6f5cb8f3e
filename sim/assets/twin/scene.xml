<mujoco model="v2f_twin">
  <compiler angle="radian"/>

  <option timestep="0.0005" impratio="50" integrator="implicitfast" cone="elliptic"/>

  <size nkey="1"/>

  <visual>
    <global offwidth="672"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.2 0.2 0.2"/>
  </visual>

  <asset>
    <texture type="2d" colorspace="auto" name="floor" builtin="checker" rgb1="0.32 0.33 0.35" rgb2="0.28 0.29 0.31" width="256" height="256"/>
    <texture type="2d" colorspace="auto" name="table" builtin="flat" mark="random" rgb1="0.8 0.78 0.74" rgb2="0.8 0.78 0.74" markrgb="0.7 0.68 0.64" random="0.05" width="512" height="512"/>
    <texture type="2d" colorspace="sRGB" name="date" file="date.png"/>
    <material name="floor" texture="floor" texrepeat="8 8" specular="0.3" shininess="0.3"/>
    <material name="table" texture="table" texrepeat="2 2" specular="0.1" shininess="0.1"/>
    <material name="stand" specular="0.2" shininess="0.3" rgba="0.93 0.93 0.92 1"/>
    <material name="ur_blue" shininess="0.3" rgba="0.49 0.68 0.8 1"/>
    <material name="ur_grey" shininess="0.3" rgba="0.82 0.82 0.82 1"/>
    <material name="robotiq_black" specular="0.3" shininess="0.3" rgba="0.1 0.1 0.1 1"/>
    <material name="robotiq_grey" specular="0.4" shininess="0.3" rgba="0.45 0.45 0.47 1"/>
    <material name="robotiq_pad" specular="0.1" shininess="0.3" rgba="0.19 0.19 0.19 1"/>
    <material name="load_cell" specular="0.6" shininess="0.6" rgba="0.75 0.75 0.78 1"/>
    <material name="date" texture="date" specular="0.25" shininess="0.35"/>
    <mesh name="date" content_type="model/obj" file="date.obj"/>
  </asset>

  <worldbody>
    <geom name="floor" size="3 3 0.1" type="plane" conaffinity="3" material="floor"/>
    <light name="key" pos="0.9 -0.6 2.2" dir="-0.232873 0.279448 -0.931493" diffuse="0.75 0.75 0.75"/>
    <light name="fill" castshadow="false" pos="0.3 0.8 2" dir="0.0939682 -0.328889 -0.939682" diffuse="0.35 0.35 0.35" specular="0.1 0.1 0.1"/>
    <body name="table" pos="0.45 0 0.75">
      <geom name="table_top" size="0.6 0.5 0.02" pos="0 0 -0.02" type="box" conaffinity="3" material="table"/>
      <geom size="0.025 0.025 0.355" pos="-0.55 -0.45 -0.395" type="box" material="ur_grey"/>
      <geom size="0.025 0.025 0.355" pos="-0.55 0.45 -0.395" type="box" material="ur_grey"/>
      <geom size="0.025 0.025 0.355" pos="0.55 -0.45 -0.395" type="box" material="ur_grey"/>
      <geom size="0.025 0.025 0.355" pos="0.55 0.45 -0.395" type="box" material="ur_grey"/>
    </body>
    <body name="pick_stand" pos="0.8 -0.05 0.75">
      <geom name="pick_stand" size="0.025 0.006 0.03" pos="0 0 0.03" type="box" conaffinity="3" friction="0.6" material="stand"/>
      <geom size="0.03 0.03 0.002" pos="0 0 0.002" type="box" conaffinity="3" material="stand"/>
    </body>
    <body name="place_stand" pos="0.8 0.05 0.75">
      <geom name="place_stand" size="0.025 0.006 0.03" pos="0 0 0.03" type="box" conaffinity="3" friction="0.6" material="stand"/>
      <geom size="0.03 0.03 0.002" pos="0 0 0.002" type="box" conaffinity="3" material="stand"/>
    </body>
    <body name="zed" pos="0.8 -0.05 1.045" quat="0.707107 0 0 -0.707107">
      <camera name="zed_left" resolution="672 376" pos="-0.0315 0 0" sensorsize="0.000672 0.000376" focalpixel="366 366"/>
      <camera name="zed_right" resolution="672 376" pos="0.0315 0 0" sensorsize="0.000672 0.000376" focalpixel="366 366"/>
    </body>
    <body name="ur10e_base" pos="0 0 0.75">
      <geom name="ur10e_base_geom" size="0.095 0.045" pos="0 0 0.045" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_grey"/>
      <body name="shoulder_link" gravcomp="1">
        <inertial pos="0.021 0 0.1537" mass="7.369" diaginertia="0.030414 0.030414 0.0207253"/>
        <joint name="shoulder_pan" range="-6.28319 6.28319" armature="0.1" damping="350"/>
        <geom name="shoulder_link_housing" size="0.075 0.0825" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_blue"/>
        <geom name="shoulder_link_tube" size="0.06 0.09035" pos="0 0 0.09035" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" group="2" material="ur_grey"/>
        <geom name="shoulder_link_collision" size="0.075 0.09035" pos="0 0 0.09035" quat="0 1 0 0" type="capsule" contype="2" group="3" rgba="0.5 0.5 0.5 0.3"/>
        <body name="upper_arm_link" pos="0 0 0.1807" quat="0.707107 0.707107 0 0" gravcomp="1">
          <inertial pos="-0.2327 0 0.158" mass="13.051" diaginertia="0.426633 0.426633 0.0367059"/>
          <joint name="shoulder_lift" range="-6.28319 6.28319" armature="0.1" damping="350"/>
          <geom name="upper_arm_link_housing" size="0.075 0.0825" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_blue"/>
          <geom name="upper_arm_link_tube" size="0.06 0.30635" pos="-0.30635 0 0" quat="0.707107 0 0.707107 0" type="capsule" contype="0" conaffinity="0" group="2" material="ur_grey"/>
          <geom name="upper_arm_link_collision" size="0.075 0.30635" pos="-0.30635 0 0" quat="0.707107 0 0.707107 0" type="capsule" contype="2" group="3" rgba="0.5 0.5 0.5 0.3"/>
          <body name="forearm_link" pos="-0.6127 0 0" gravcomp="1">
            <inertial pos="-0.33155 0 0.068" mass="3.989" diaginertia="0.11218 0.11218 0.0071802"/>
            <joint name="elbow" range="-3.14159 3.14159" armature="0.1" damping="200"/>
            <geom name="forearm_link_housing" size="0.06 0.066" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_blue"/>
            <geom name="forearm_link_tube" size="0.048 0.285775" pos="-0.285775 0 0" quat="0.707107 0 0.707107 0" type="capsule" contype="0" conaffinity="0" group="2" material="ur_grey"/>
            <geom name="forearm_link_collision" size="0.06 0.285775" pos="-0.285775 0 0" quat="0.707107 0 0.707107 0" type="capsule" contype="2" group="3" rgba="0.5 0.5 0.5 0.3"/>
            <body name="wrist_1_link" pos="-0.57155 0 0" gravcomp="1">
              <inertial pos="0 -0.018 0.18115" mass="2.1" diaginertia="0.00637056 0.00637056 0.00212625"/>
              <joint name="wrist_1" range="-6.28319 6.28319" armature="0.1" damping="30"/>
              <geom name="wrist_1_link_housing" size="0.045 0.0495" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_grey"/>
              <geom name="wrist_1_link_tube" size="0.036 0.087075" pos="0 0 0.087075" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" group="2" material="ur_grey"/>
              <geom name="wrist_1_link_collision" size="0.045 0.087075" pos="0 0 0.087075" quat="0 1 0 0" type="capsule" contype="2" group="3" rgba="0.5 0.5 0.5 0.3"/>
              <body name="wrist_2_link" pos="0 0 0.17415" quat="0.707107 0.707107 0 0" gravcomp="1">
                <inertial pos="0 0.018 0.11285" mass="1.98" diaginertia="0.00337244 0.00337244 0.00200475"/>
                <joint name="wrist_2" range="-6.28319 6.28319" armature="0.1" damping="30"/>
                <geom name="wrist_2_link_housing" size="0.045 0.0495" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_grey"/>
                <geom name="wrist_2_link_tube" size="0.036 0.059925" pos="0 0 0.059925" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" group="2" material="ur_grey"/>
                <geom name="wrist_2_link_collision" size="0.045 0.059925" pos="0 0 0.059925" quat="0 1 0 0" type="capsule" contype="2" group="3" rgba="0.5 0.5 0.5 0.3"/>
                <body name="wrist_3_link" pos="0 0 0.11985" quat="0.707107 -0.707107 0 0" gravcomp="1">
                  <inertial pos="0 0 0.09055" mass="0.615" diaginertia="0.00100752 0.00100752 0.000622687"/>
                  <joint name="wrist_3" range="-6.28319 6.28319" armature="0.1" damping="30"/>
                  <geom name="wrist_3_link_housing" size="0.045 0.0495" type="cylinder" contype="0" conaffinity="0" group="2" material="ur_grey"/>
                  <geom name="wrist_3_link_tube" size="0.036 0.058275" pos="0 0 0.058275" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" group="2" material="ur_grey"/>
                  <geom name="wrist_3_link_collision" size="0.045 0.058275" pos="0 0 0.058275" quat="0 1 0 0" type="capsule" contype="2" group="3" rgba="0.5 0.5 0.5 0.3"/>
                  <site name="attachment_site" pos="0 0 0.11655" group="4"/>
                  <body name="flange" pos="0 0 0.11655">
                    <body name="gripper_base" gravcomp="1">
                      <inertial pos="0 0 0.05" mass="0.825" diaginertia="0.0012 0.0012 0.0008"/>
                      <geom name="coupling" size="0.0375 0.007" pos="0 0 0.007" type="cylinder" contype="0" conaffinity="0" group="2" material="robotiq_black"/>
                      <geom name="housing" size="0.03 0.045 0.042" pos="0 0 0.056" type="box" contype="2" group="2" material="robotiq_black"/>
                      <site name="tcp" size="0.003" pos="0 0 0.156" group="4"/>
                      <body name="left_finger" pos="0 0.0425 0.156">
                        <inertial pos="0 0.012 -0.03" mass="0.05" diaginertia="2e-05 2e-05 5e-06"/>
                        <joint name="left_finger_slide" type="slide" range="0 0.0425" armature="0.01" axis="0 -1 0"/>
                        <geom name="left_finger_plate" size="0.011 0.005 0.045" pos="0 0.017 -0.02" type="box" contype="0" conaffinity="0" group="2" material="robotiq_grey"/>
                        <geom name="left_load_cell_body" size="0.008 0.004 0.008" pos="0 0.012 0" type="box" contype="0" conaffinity="0" group="2" material="load_cell"/>
                        <body name="left_pad" pos="0 0.004 0">
                          <inertial pos="0 0 0" mass="0.01" diaginertia="1.5e-06 1.5e-06 5e-07"/>
                          <joint name="left_pad_layer" type="slide" solreflimit="-1000000 -2000" stiffness="500" range="0 0.004" armature="0.0001" damping="4.47214" axis="0 1 0"/>
                          <geom name="left_pad" size="0.011 0.004 0.01875" type="box" contype="2" group="2" priority="1" friction="0.3" solref="0.002" solimp="0.95 0.99" material="robotiq_pad"/>
                          <site name="left_load_cell" size="0.004" pos="0 0.008 0" quat="0.707107 0.707107 0 0" group="4"/>
                        </body>
                      </body>
                      <body name="right_finger" pos="0 -0.0425 0.156">
                        <inertial pos="0 -0.012 -0.03" mass="0.05" diaginertia="2e-05 2e-05 5e-06"/>
                        <joint name="right_finger_slide" type="slide" range="0 0.0425" armature="0.01" axis="0 1 0"/>
                        <geom name="right_finger_plate" size="0.011 0.005 0.045" pos="0 -0.017 -0.02" type="box" contype="0" conaffinity="0" group="2" material="robotiq_grey"/>
                        <geom name="right_load_cell_body" size="0.008 0.004 0.008" pos="0 -0.012 0" type="box" contype="0" conaffinity="0" group="2" material="load_cell"/>
                        <body name="right_pad" pos="0 -0.004 0">
                          <inertial pos="0 0 0" mass="0.01" diaginertia="1.5e-06 1.5e-06 5e-07"/>
                          <joint name="right_pad_layer" type="slide" solreflimit="-1000000 -2000" stiffness="500" range="0 0.004" armature="0.0001" damping="4.47214" axis="0 -1 0"/>
                          <geom name="right_pad" size="0.011 0.004 0.01875" type="box" contype="2" group="2" priority="1" friction="0.3" solref="0.002" solimp="0.95 0.99" material="robotiq_pad"/>
                          <site name="right_load_cell" size="0.004" pos="0 -0.008 0" quat="0.707107 -0.707107 0 0" group="4"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="date" pos="0.8 -0.05 0.82218">
      <inertial pos="0 0 0" mass="0.0106076" diaginertia="6.69848e-07 8.14841e-07 8.75675e-07"/>
      <joint name="date_free" type="free"/>
      <geom name="date_visual" quat="1 0 0 0" type="mesh" contype="0" conaffinity="0" group="1" density="0" material="date" mesh="date"/>
      <geom name="date_collision" size="0.0155097 0.0131228 0.0119805" type="ellipsoid" conaffinity="3" group="3" friction="0.6" rgba="0.8 0.3 0.1 0.4" density="0"/>
    </body>
  </worldbody>

  <contact>
    <pair geom1="left_pad" geom2="date_collision" name="left_pad_date" condim="4" friction="0.3 0.3 0.002" solref="-538799 -1468.06" solimp="0.3 0.7992 0.00101466 0.5 1"/>
    <pair geom1="right_pad" geom2="date_collision" name="right_pad_date" condim="4" friction="0.3 0.3 0.002" solref="-538799 -1468.06" solimp="0.3 0.7992 0.00101466 0.5 1"/>
    <exclude body1="table" body2="shoulder_link"/>
    <exclude body1="left_pad" body2="right_pad"/>
    <exclude body1="left_pad" body2="date"/>
    <exclude body1="right_pad" body2="date"/>
  </contact>

  <tendon>
    <fixed name="fingers" springlength="0">
      <joint joint="left_finger_slide" coef="0.5"/>
      <joint joint="right_finger_slide" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <joint joint1="left_finger_slide" joint2="right_finger_slide"/>
  </equality>

  <actuator>
    <general name="shoulder_pan" joint="shoulder_pan" ctrlrange="-6.28319 6.28319" forcerange="-330 330" input="pos" biastype="affine" gainprm="4000" biasprm="0 -4000"/>
    <general name="shoulder_lift" joint="shoulder_lift" ctrlrange="-6.28319 6.28319" forcerange="-330 330" input="pos" biastype="affine" gainprm="4000" biasprm="0 -4000"/>
    <general name="elbow" joint="elbow" ctrlrange="-3.14159 3.14159" forcerange="-150 150" input="pos" biastype="affine" gainprm="3500" biasprm="0 -3500"/>
    <general name="wrist_1" joint="wrist_1" ctrlrange="-6.28319 6.28319" forcerange="-56 56" input="pos" biastype="affine" gainprm="3200" biasprm="0 -3200"/>
    <general name="wrist_2" joint="wrist_2" ctrlrange="-6.28319 6.28319" forcerange="-56 56" input="pos" biastype="affine" gainprm="3200" biasprm="0 -3200"/>
    <general name="wrist_3" joint="wrist_3" ctrlrange="-6.28319 6.28319" forcerange="-56 56" input="pos" biastype="affine" gainprm="3200" biasprm="0 -3200"/>
    <general name="fingers" tendon="fingers" ctrlrange="0 255" forcerange="-470 470" biastype="affine" gainprm="22.467" biasprm="-67.4009 -120000 -240"/>
  </actuator>

  <sensor>
    <force site="left_load_cell" name="left_load_cell"/>
    <force site="right_load_cell" name="right_load_cell"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="2.0805 -1.9343 2.7953 -0.861 0.5097 -1.5708 0 0 0 0 0.8 -0.05 0.82218 1 0 0 0" ctrl="2.0805 -1.9343 2.7953 -0.861 0.5097 -1.5708 3"/>
  </keyframe>
</mujoco>
