# Hypothetical next states from the current cell without moving (Algorithm 1's "try out each action").
uint64 step              # world step at which the probe was drawn
uint32 state             # the cell probed from
uint32 candidates        # C: 5 actions, or 5^T action sequences
uint32 samples           # n per candidate
uint32 length            # L: steps per trajectory (1 for single actions)
uint32[] next_states     # C x n x L, row-major
