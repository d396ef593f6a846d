def loop_tuning(object_mass_kg):
    """The values that change the detuned loop for a box of `object_mass_kg` kg: {"ik": {field: value},
    "controller": {field: value}} (gains in N*m/rad and N*m*s/rad for the arm's 7 joints)."""
    ### BEGIN SOLUTION
    from mmtrack.config.scenario import ControllerParams, scenario_from_dict
    from mmtrack.course.exercises.loop_tuning import variant_data
    from mmtrack.evaluation.lyapunov import predicted_sag, sag_team
    from mmtrack.model.arms import arm_models
    from mmtrack.sim.control import arm_gains

    # quick.yaml's gains hold 2 kg: the box's weight, which the paper's law leaves to the PD springs,
    # hangs on joints 1-4 (the wrist's 12 N*m limit leaves it at quick.yaml's gains)
    scenario = scenario_from_dict(variant_data(object_mass_kg))  # quick.yaml with your box
    team = sag_team(scenario)
    kp, kv = (tuple(g.tolist()) for g in arm_gains(scenario.controller, arm_models(scenario.team)[0]))

    def stiffer(s):  # joints 1-4 s times stiffer, K_v by sqrt(s): the same damping ratio
        return {"kp_arm": tuple(k * s for k in kp[:4]) + tuple(kp[4:]),
                "kv_arm": tuple(k * s**0.5 for k in kv[:4]) + tuple(kv[4:])}

    # notebook 05's compliance model (arm and bushing in series, so not quite 1/s), 0.3 mm under the 2 mm
    stiffness = 1.0
    while predicted_sag(team, ControllerParams(**stiffer(stiffness))) > 1.7e-3:
        stiffness *= 1.1
    return {"ik": {"collision_weight": 1.0}, "controller": stiffer(stiffness)}
    ### END SOLUTION
