"""The robot behind one contract: Arm, Gripper, LoadCell, StereoCamera and a Clock, in connect/observe/act style.

`sim.py` implements them on the twin; the hardware backend implements the same protocols, and the controller
(`v2f.control`) sees only these.
"""
