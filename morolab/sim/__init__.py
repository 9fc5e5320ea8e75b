"""The simulated morobot, the default backend: Smart Servo dynamics and the robot's kinematics.

>>> import morolab as ml
>>> sim = ml.SimBackend("rrr-scara")
>>> rec = sim.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30], robot=None), 10))
>>> round(rec.metrics()["max_final_joint_error_deg"], 1) < 5
True
"""

from .backend import SimBackend
from .servo import ServoDynamics, servo_set

__all__ = ["SimBackend", "ServoDynamics", "servo_set"]
