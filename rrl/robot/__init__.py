"""The virtual RIKO 106 arm.

- :mod:`rrl.robot.pose`: user poses ``[x y z mm, roll pitch yaw deg]`` <-> 4x4 matrices
  in metres, pose errors and interpolation (numpy only).
- :mod:`rrl.robot.kinematics`: forward and inverse kinematics, Jacobian, limits and
  singularity checks of the arm in ``riko106.urdf`` (the one module importing pinocchio).

Nothing is imported here, so that ``rrl.robot.pose`` can be used without loading
pinocchio.
"""
