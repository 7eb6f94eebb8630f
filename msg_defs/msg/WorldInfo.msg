# What every node knows of the world, published latched by the gridworld (the world node) on
# `world`: the other nodes build their models and displays from it, never from the world itself.
std_msgs/Header header
string name
uint32 n_states
string[] action_names         # in index order: their count is the number of actions
uint32[] successor_offsets    # S + 1 values: the successors of state s are successors[offsets[s]:offsets[s + 1]]
uint32[] successors           # sorted per state: the states a row (s, a) may reach under support 'neighbours'
bool[] traps                  # per state: a sink the agent is reset from (lava, an environment's terminal state)
int32[] state_cells           # per state, its cell of `map` (row by row among its free cells); empty: no map
nav_msgs/OccupancyGrid map    # the cells, as published on `map` (0 x 0 where the world has none)
