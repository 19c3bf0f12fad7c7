"""What the plant, the controller and the estimator share: the 3-DOF model and its
compiled kernels, the jets' geometry and effectiveness, the PWM map, the vehicle
description. It imports only the shared leaves."""
