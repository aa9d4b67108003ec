# What the tracking controller did on one tick.
std_msgs/Header header
# Controller that produced the command ("cc" or "mpc").
string controller
# Wall-clock time of the controller's computation for this tick [ms].
float64 solve_time_ms
# Solver status text ("solved", "solved inaccurate", "primal infeasible", ...; "ok" for CC).
string solver_status
# Solver iterations (0 for CC).
int32 iterations
# True when the command came from the shifted previous solution instead of a fresh solve.
bool fallback_used
# Names of the constraints or limits active on the returned command.
string[] active_constraints
# Objective value of the solved problem (0 where not applicable).
float64 cost
