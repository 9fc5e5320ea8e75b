"""The simulated morobot, the default backend: Smart Servo dynamics and the robot's kinematics.

>>> import morolab as ml
>>> sim = ml.SimBackend("rrr-scara")
>>> rec = sim.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30], robot=None), 10))
>>> round(rec.metrics()["max_final_joint_error_deg"], 1) < 5
True

Many moves at once, the same dynamics and metrics as arrays:

>>> batch = ml.simulate_many(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10), seeds=range(50))
>>> len(batch), int(batch.stops.max())
(50, 0)
"""

from .sim_backend import SimBackend
from .batch_run import BatchMetrics, simulate_many
from .servo import PERTURBED, ServoArray, ServoDynamics, perturbed_servo_set, servo_set

__all__ = ["SimBackend", "ServoDynamics", "ServoArray", "servo_set", "perturbed_servo_set", "PERTURBED", "simulate_many",
           "BatchMetrics"]
