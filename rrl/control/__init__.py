"""Control models of the virtual RIKO 106: the joint servo and the force-loop designer.

- :mod:`rrl.control.servo`: single-joint model of the paper's section 2.1, exact ZOH
  stepping of n identical joints (:class:`JointServos`).
- :mod:`rrl.control.design`: discrete root locus of the force loop, critical and
  design gains (:func:`design_force_loop`).
"""

from rrl.control.servo import JointServos, ServoParams, paper_joint3

__all__ = ["JointServos", "ServoParams", "paper_joint3"]
