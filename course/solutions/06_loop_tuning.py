def loop_tuning():
    """The values that change the detuned loop: {"ik": {field: value}, "controller": {field: value}}
    (gains in N*m/rad and N*m*s/rad for the arm's 7 joints)."""
    ### BEGIN SOLUTION
    return {
        "ik": {"collision_weight": 1.0},  # eq. (13)'s collision term back on: the bases steer round the blocks
        "controller": {  # eq. (14)'s arm gains stiff enough that the object's weight sags it by under 1 mm
            "kp_arm": (6000.0, 6000.0, 6000.0, 6000.0, 1500.0, 1500.0, 200.0),
            "kv_arm": (150.0, 150.0, 150.0, 150.0, 15.0, 15.0, 4.0),
        },
    }
    ### END SOLUTION
