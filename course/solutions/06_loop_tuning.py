def loop_tuning():
    """The values that change the detuned loop: {"ik": {field: value}, "controller": {field: value}}
    (gains in N*m/rad and N*m*s/rad for the arm's 7 joints)."""
    ### BEGIN SOLUTION
    # eq. (13)'s collision term back on: the bases steer round the blocks instead of into them
    collision_term_on = {"collision_weight": 1.0}
    # eq. (14)'s arm gains stiff enough that the object's weight sags the grasp by under 1 mm
    stiff_arms = {"kp_arm": (6000.0, 6000.0, 6000.0, 6000.0, 1500.0, 1500.0, 200.0),
                  "kv_arm": (150.0, 150.0, 150.0, 150.0, 15.0, 15.0, 4.0)}
    return {"ik": collision_term_on, "controller": stiff_arms}
    ### END SOLUTION
