# The agent's state after a step (or at start), published by the gridworld on `state`.
std_msgs/Header header   # frame_id "map"
uint64 step              # steps executed so far
uint32 state             # state index (free cells numbered row by row)
int32 x                  # cell column
int32 y                  # cell row, counted from the top line of the map
bool reset               # true when the agent was just moved out of lava (not a model transition)
