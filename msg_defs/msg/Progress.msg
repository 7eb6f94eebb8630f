# The explorer's progress, published on `progress`.
std_msgs/Header header
uint64 steps_done
uint64 steps_total
float64 steps_per_second
string criterion
uint32 horizon
string objective
uint64[] visits          # steps started in each state
uint64[] action_counts   # executed actions: left, right, up, down, stay
uint64 lava_entries
uint64 resets
float64 step_p50_ms      # wall time of the steps executed since the explorer started: median,
float64 step_p99_ms      # 99th percentile
float64 step_max_ms      # and the slowest, ms (NaN before the first step)
