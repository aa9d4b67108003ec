# Parameters of every node of the graph, as used by scripts/launch and scripts/demo. Each node
# declares its parameters with a description and a range; only values that differ from the
# node's defaults (the paper's values) need to stand here. The launcher lays the run's choices
# (scenario, controller, set speed, bag path) over this file and writes the result beside the bag.
/**:
  ros__parameters:
    use_sim_time: true
sim:
  ros__parameters:
    control_period_s: 0.02
    sensing_delay_s: 0.065
tracker:
  ros__parameters:
    # The paper's T_delay exists once in the loop: the sim delays its sensing by it
    # (sim.sensing_delay_s above), so the CC's own delay blocks, which model that same sensor
    # delay in the paper's co-simulation, are set to 0 here instead of counting it twice.
    cc.current_deviation_delay_s: 0.0
    cc.preview_delay_s: 0.0
