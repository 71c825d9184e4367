"""Control: the 100 Hz command loop to the robot's MPC/WBIC controller and its safety layer."""
