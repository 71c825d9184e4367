"""Planning: the OMPL global planner (and the paper's A* baseline) and the CasADi local MPC."""
