"""V2F: vision-informed grasp force prediction for damage-aware robotic handling of date fruits.

Layers, bottom to top; a module imports only from its own layer or a lower one (function-local imports included):

- L0 `v2f.errors`, `v2f.io`, `v2f.config`, `v2f.exact` (arithmetic with the same bits on every CPU)
- L1 `v2f.physics` (numpy and scipy); `v2f.robot`, the pure robot model (numpy, the standard library and L0 only: no mujoco, cv2 or
  torch): UR10e kinematics, 2F-85 register maths, rotations, the move planner, the camera's intrinsics, the device
  errors and protocols
- L2 `v2f.lab`
- L3 `v2f.model`
- L4 `v2f.sim` (physics, lab, robot; never vision, control or hw); `v2f.hw`, whose drivers import only the robot
  model (never sim, an emulator or control), while `v2f.hw.emulators` may use sim and robot
- L5 `v2f.vision` (the robot model for `Intrinsics`; only `v2f.vision.synthetic`, the twin-rendered training and
  evaluation scenes, imports sim)
- L6 `v2f.control`, `v2f.viz`, `v2f.plots`
- L7 `v2f.campaign`
- L8 `v2f.cli`
"""

__version__ = "0.1.0"
