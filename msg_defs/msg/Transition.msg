# One executed step, as the forward model observes it. Published by the gridworld on `transition`.
std_msgs/Header header
uint64 step              # 0-based step number; step k is the (k+1)-th transition of the run
uint32 state
uint8 action             # 0 left, 1 right, 2 up, 3 down, 4 stay
uint32 next_state        # what the model observes
int32 reset_to           # -1, or the cell the agent was moved to out of lava afterwards (unobserved)
uint32[] try_outs        # next states of the executed action's try-outs from `state`, which the model learns
                         # instead of the one transition (update 'try_outs'); empty: it learns next_state
