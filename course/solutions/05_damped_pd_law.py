def damped_pd_law(plant, context, q_des, kp, kv, c):
    """tau (7,) [N m] at the arm state in `context`: q_des (7,) rad, kp, kv (7,) gain diagonals, c the
    extra damping's coefficient [N m s^3 / rad^3]."""
    ### BEGIN SOLUTION
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    g = -plant.CalcGravityGeneralizedForces(context)
    return -kp * (q - q_des) - (kv + c * (v @ v)) * v + g
    ### END SOLUTION
