# Parameters of every node of the graph, as used by scripts/launch and scripts/demo. Each node
# declares its parameters with a description and a range; only values that differ from the
# node's defaults (the paper's values) stand here, each with the reason. The launcher lays the
# run's choices (scenario, controller, set speed, bag path) over this file and writes the result
# beside the bag (<run>.params.yaml).
/**:
  ros__parameters:
    use_sim_time: true
sim:
  ros__parameters:
    control_period_s: 0.02
    # The paper's T_delay: the loop's one sensing delay.
    sensing_delay_s: 0.065
tracker:
  ros__parameters:
    # The paper's T_delay exists once in the loop: the sim delays its sensing by it, so the
    # CC's own delay blocks, which model that same sensor delay in the paper's co-simulation,
    # are set to 0 here instead of counting it twice.
    cc.current_deviation_delay_s: 0.0
    cc.preview_delay_s: 0.0
    # G_out softens the feedback on the deviation only; the path's own bend ahead (Delta y_L2
    # of eq. 6) is not scaled (cc_controller's docstring). scripts/demo also runs the paper's
    # letter (false) for comparison.
    cc.unscaled_path_term: true
    # The MPC predicts its initial state over the known sensing delay and the steering lag
    # before solving (mpc_controller's docstring); the values are the sim's sensing delay and
    # the steering actuator's time constant (config/vehicle.yaml).
    mpc.sensing_delay_s: 0.065
    mpc.actuator_delay_s: 0.05
