"""The robot model, pure (numpy and the standard library only): the UR10e's kinematics (`ur10e.py`), the 2F-85's
register maths (`gripper_2f85.py`), rotations (`so3.py`), the move planner (`planner.py`), the side grasp
(`grasp.py`), the camera's intrinsics (`camera.py`), the device errors (`faults.py`), and the device protocols every
backend implements (`interfaces.py`): Arm, Gripper, LoadCell, StereoCamera and a Clock, in connect/observe/act style.

`v2f.sim.backend` implements the protocols on the twin and `v2f.hw` on the real cell; the controller
(`v2f.control`) sees only these.
"""
